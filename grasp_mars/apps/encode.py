"""``grasp-mars-encode``: a derived dataset D2 = D + ``observation.environment_state`` (512,), the
depth image's embedding, on every frame.

    grasp-mars-encode --dataset.root=datasets/random_pile --encoder.path=outputs/encoder \\
        --output_dir=datasets/random_pile_encoded

D is only read. D2 is a new LeRobot dataset with every feature of D, frame for frame, plus the
state; ``meta/grasp_mars_encoder.json`` records which encoder made it (its folder, config and
the sha256 of its weights) and from which dataset.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from tqdm import tqdm

from grasp_mars.data import features as F
from grasp_mars.data import writer
from grasp_mars.data.loading import (
    LEROBOT_DEFAULT_KEYS,
    DatasetSpec,
    read_columns,
    read_info,
    require_feature,
)
from grasp_mars.io import UserError, write_json
from grasp_mars.perception.encoded import (
    ENCODER_META,
    EncoderPath,
    encoder_identity,
    load_encoder,
)


@dataclass
class EncodeConfig:
    """Add the encoder's state to every frame of a dataset, as a new dataset."""

    dataset: DatasetSpec = field(default_factory=DatasetSpec)
    encoder: EncoderPath = field(default_factory=EncoderPath)
    output_dir: str | None = None
    """The derived dataset's folder (must not exist)."""
    repo_id: str | None = None
    """Repo id of the derived dataset (default grasp_mars/DIRNAME)."""
    batch_size: int = 256
    """Images per encoder batch."""


def encode(cfg: EncodeConfig) -> dict:
    if not cfg.dataset.root or not cfg.output_dir:
        raise UserError("--dataset.root and --output_dir are required")
    src = Path(cfg.dataset.root).resolve()
    out = Path(cfg.output_dir).resolve()
    if out.exists():
        raise UserError(f"output_dir {out} already exists; choose another folder")
    if out == src:
        raise UserError("output_dir must differ from dataset.root (the source is never modified)")
    enc = load_encoder(cfg.encoder.path)
    info = read_info(src)
    require_feature(info, F.DEPTH, src)
    if F.ENV_STATE in info["features"]:
        raise UserError(f"dataset {src} already has {F.ENV_STATE}")
    keys = [  # the camera image is for viewers: the derived dataset keeps the exact depth
        k
        for k, f in info["features"].items()
        if k not in LEROBOT_DEFAULT_KEYS and f.get("dtype") not in ("image", "video")
    ]
    cols = read_columns(src, [*keys, "episode_index", "task_index"])
    t0 = time.perf_counter()
    states = enc.encode(cols[F.DEPTH], batch_size=cfg.batch_size)
    encode_s = time.perf_counter() - t0
    features = {
        k: {kk: info["features"][k][kk] for kk in ("dtype", "shape", "names")} for k in keys
    }
    for f in features.values():
        f["shape"] = tuple(f["shape"])
    features[F.ENV_STATE] = {"dtype": "float32", "shape": (enc.config.state_dim,), "names": None}

    import pandas as pd

    tasks = pd.read_parquet(src / "meta" / "tasks.parquet")
    task_names = {int(i): name for name, i in zip(tasks.index, tasks["task_index"], strict=True)}
    episodes = cols["episode_index"]
    ep_ids = np.unique(episodes)

    def frames_of(ep):
        for i in np.flatnonzero(episodes == ep):
            yield {k: cols[k][i] for k in keys} | {F.ENV_STATE: states[i]}

    ep_tasks = [
        task_names[int(cols["task_index"][np.flatnonzero(episodes == ep)[0]])] for ep in ep_ids
    ]
    repo_id = cfg.repo_id or f"grasp_mars/{out.name}"
    writer.write_episodes(
        out,
        repo_id,
        features,
        (list(frames_of(ep)) for ep in tqdm(ep_ids, desc="encode", unit="episode")),
        tasks=ep_tasks,
    )
    identity = {
        "encoder": encoder_identity(cfg.encoder.path),
        "source_dataset": str(src),
        "state_key": F.ENV_STATE,
        "frames": int(len(states)),
        "images_per_s": float(len(states) / encode_s) if encode_s > 0 else None,
    }
    write_json(out / "meta" / ENCODER_META, identity)
    print(
        f"wrote {len(ep_ids)} episodes ({len(states)} frames) with {F.ENV_STATE} to {out}; "
        f"encoding ran at {identity['images_per_s']:.0f} images/s"
    )
    return identity
