"""``grasp-mars-probe-encoder``: does the 512-d state locate the objects?

    grasp-mars-probe-encoder --dataset.root=datasets/random_pile --encoder.path=outputs/encoder \\
        --output_dir=outputs/probe

Fits the ridge heatmap probe of :mod:`grasp_mars.perception.probe` on the training rounds and
reports the mean xy error of the objects it locates on the held-out rounds (the last
``test_fraction`` of the episodes), for the trained encoder and for the same CNN with random
weights (same normalisation), side by side. Writes ``probe.json`` (``trained_xy_error_m``,
``random_xy_error_m`` and the details) and ``probe_table.md``.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field

import numpy as np
import torch

from grasp_mars.data import features as F
from grasp_mars.data.loading import DatasetSpec, read_columns, read_info, require_feature
from grasp_mars.io import UserError, markdown_table, prepare_output_dir, versions, write_json
from grasp_mars.perception.encoded import EncoderPath, encoder_identity, load_encoder
from grasp_mars.perception.encoder import DepthEncoder
from grasp_mars.perception.probe import ProbeConfig, probe_states


@dataclass
class ProbeEncoderConfig:
    """Probe an encoder's state for object positions."""

    dataset: DatasetSpec = field(default_factory=DatasetSpec)
    encoder: EncoderPath = field(default_factory=EncoderPath)
    output_dir: str | None = None
    """Folder for probe.json and probe_table.md (must not exist or be empty)."""
    probe: ProbeConfig = field(default_factory=ProbeConfig)
    test_fraction: float = 0.2
    """Share of episodes (the last ones) held out for the reported error."""
    frames: str = "fresh"
    """fresh (the observations that reach the policy) | all (every frame)."""
    random_seed: int = 0
    """Seed of the random-weights baseline CNN."""


def probe_encoder(cfg: ProbeEncoderConfig) -> dict:
    if not cfg.dataset.root or not cfg.output_dir:
        raise UserError("--dataset.root and --output_dir are required")
    if cfg.frames not in ("fresh", "all"):
        raise UserError(f"frames must be fresh or all, got {cfg.frames!r}")
    if not 0.0 < cfg.test_fraction < 1.0:
        raise UserError(f"test_fraction must be in (0, 1), got {cfg.test_fraction}")
    enc = load_encoder(cfg.encoder.path)
    info = read_info(cfg.dataset.root)
    require_feature(info, F.DEPTH, cfg.dataset.root)
    require_feature(info, F.OBJECTS, cfg.dataset.root)
    cols = read_columns(cfg.dataset.root, [F.DEPTH, F.OBJECTS, F.FRESH, "episode_index"])
    keep = cols[F.FRESH][:, 0] if cfg.frames == "fresh" else np.ones(len(cols[F.DEPTH]), bool)
    depth, env, eps = cols[F.DEPTH][keep], cols[F.OBJECTS][keep], cols["episode_index"][keep]
    ep_ids = np.unique(eps)
    if len(ep_ids) < 2:
        raise UserError("the probe needs at least 2 episodes (train and held-out)")
    n_test = max(1, int(round(cfg.test_fraction * len(ep_ids))))
    test = np.isin(eps, ep_ids[len(ep_ids) - n_test :])
    out = prepare_output_dir(cfg.output_dir)

    torch.manual_seed(cfg.random_seed)
    random_enc = DepthEncoder(enc.config)
    random_enc.set_background(enc.background_m.numpy())  # the same input, random weights
    random_enc.set_normalization(float(enc.depth_mean_m), float(enc.depth_std_m))
    results = {}
    for name, model in (("trained", enc), ("random", random_enc)):
        s = model.encode(depth)
        results[name] = probe_states(s[~test], env[~test], s[test], env[test], cfg.probe)
    report = {
        "trained_xy_error_m": results["trained"]["xy_error_m"],
        "random_xy_error_m": results["random"]["xy_error_m"],
        "trained": results["trained"],
        "random": results["random"],
        "episodes_train": int(len(ep_ids) - n_test),
        "episodes_test": int(n_test),
        "encoder": encoder_identity(cfg.encoder.path),
        "config": asdict(cfg),
        "versions": versions(),
    }
    write_json(out / "probe.json", report)
    table = markdown_table(
        ["encoder", "mean xy error (cm)", "median (cm)", "heatmap R2", "objects"],
        [
            [
                name,
                100 * r["xy_error_m"],
                100 * r["xy_error_median_m"],
                r["heatmap_r2"],
                r["objects_probed"],
            ]
            for name, r in results.items()
        ],
    )
    (out / "probe_table.md").write_text(table)
    print(table)
    print(f"wrote {out / 'probe.json'}")
    return report
