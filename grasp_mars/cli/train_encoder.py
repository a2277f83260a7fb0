"""``grasp-mars-train-encoder``: train the depth CNN on a dataset's depth frames.

    grasp-mars-train-encoder --dataset.root=datasets/random_pile --output_dir=outputs/encoder

Default objective, self-supervised: a depth autoencoder (the 512-d state must reconstruct the
normalised depth image minus the empty-cell background, with pixels of objects weighted
``1 + foreground_weight``). ``--aux_weight`` > 0 adds an auxiliary loss on
``observation.environment_state``: a linear head from the state to the probe's object heatmap.
Writes ``config.json``, ``model.safetensors``, ``normalization.json`` (the encoder folder),
``train_log.jsonl`` and ``loss.png``.
"""

from __future__ import annotations

import json
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
import torch
from torch import nn
from tqdm import tqdm

from grasp_mars.cli.common import DatasetSpec, UserError, prepare_output_dir, run_cli, versions
from grasp_mars.data import features as F
from grasp_mars.data.loading import read_columns, read_info, require_feature
from grasp_mars.perception.encoder import DepthDecoder, DepthEncoder, EncoderConfig
from grasp_mars.perception.probe import ProbeConfig, heatmaps, objects_xy


@dataclass
class TrainEncoderConfig:
    """Train the depth encoder."""

    dataset: DatasetSpec = field(default_factory=DatasetSpec)
    output_dir: str | None = None
    """Encoder folder to create (must not exist or be empty)."""
    encoder: EncoderConfig = field(default_factory=EncoderConfig)
    steps: int = 2000
    """Optimiser steps."""
    batch_size: int = 64
    """Depth images per step."""
    lr: float = 1e-3
    """Adam learning rate."""
    aux_weight: float = 0.0
    """Weight of the auxiliary object-heatmap loss (0 = purely self-supervised)."""
    foreground_weight: float = 10.0
    """Extra reconstruction weight on pixels nearer than the background by > 5 mm (needs
    --encoder.subtract_background=true): objects cover a few percent of the image, and an unweighted
    reconstruction spends the state on the table."""
    val_fraction: float = 0.1
    """Share of episodes (the last ones) held out for the validation loss."""
    log_every: int = 100
    """Steps between log lines (train and validation loss)."""
    seed: int = 0
    """Seed of initialisation and batch order."""


def load_depth(root: str, want_env: bool = False) -> dict[str, np.ndarray]:
    info = read_info(root)
    require_feature(info, F.DEPTH, root)
    keys = [F.DEPTH, "episode_index"] + ([F.ENV_STATE] if want_env else [])
    cols = read_columns(root, keys)
    if not np.all(np.isfinite(cols[F.DEPTH])):
        raise ValueError(f"dataset {root} has NaN or infinite depth")
    return cols


def train_encoder(cfg: TrainEncoderConfig) -> dict:
    if not cfg.dataset.root:
        raise UserError("--dataset.root is required")
    if not cfg.output_dir:
        raise UserError("--output_dir is required")
    if cfg.steps < 1 or cfg.batch_size < 1:
        raise UserError("steps and batch_size must be >= 1")
    cfg.encoder.validate()
    cols = load_depth(cfg.dataset.root, want_env=cfg.aux_weight > 0)
    depth, episodes = cols[F.DEPTH], cols["episode_index"]
    if depth.shape[1:] != (cfg.encoder.height, cfg.encoder.width):
        raise ValueError(
            f"dataset depth is {depth.shape[1:]}, encoder expects "
            f"({cfg.encoder.height}, {cfg.encoder.width}); set --encoder.height/width"
        )
    out = prepare_output_dir(cfg.output_dir)
    torch.manual_seed(cfg.seed)
    rng = np.random.default_rng(cfg.seed)
    ep_ids = np.unique(episodes)
    n_val = max(1, int(round(cfg.val_fraction * len(ep_ids)))) if len(ep_ids) > 1 else 0
    val_eps = ep_ids[len(ep_ids) - n_val :]
    val = np.isin(episodes, val_eps)
    train_idx, val_idx = np.flatnonzero(~val), np.flatnonzero(val)

    if cfg.foreground_weight > 0 and not cfg.encoder.subtract_background:
        raise UserError(
            "--foreground_weight > 0 needs --encoder.subtract_background=true "
            "(or pass --foreground_weight=0)"
        )
    enc = DepthEncoder(cfg.encoder)
    inputs = depth[train_idx]
    if cfg.encoder.subtract_background:
        # objects are nearer than the table and cover any one pixel in a minority of frames:
        # the per-pixel 90th percentile of depth is the empty cell (table and box)
        background = np.percentile(
            depth[train_idx[:: max(1, len(train_idx) // 4000)]], 90, axis=0
        ).astype(np.float32)
        enc.set_background(background)
        inputs = inputs - background
    enc.set_normalization(inputs.mean(), inputs.std())
    dec = DepthDecoder(cfg.encoder)
    modules = nn.ModuleList([enc, dec])
    aux_head, aux_target = None, None
    if cfg.aux_weight > 0:
        pcfg = ProbeConfig()
        aux_target = heatmaps(objects_xy(cols[F.ENV_STATE], pcfg.max_object_z_m), pcfg).astype(
            np.float32
        )
        aux_head = nn.Linear(cfg.encoder.state_dim, aux_target.shape[1])
        modules.append(aux_head)
    opt = torch.optim.Adam(modules.parameters(), lr=cfg.lr)
    depth_t = torch.as_tensor(depth)

    def losses(idx: np.ndarray) -> tuple[torch.Tensor, torch.Tensor]:
        x = depth_t[idx]
        state = enc(x)
        target = enc.preprocess(x)
        weight = 1.0
        if cfg.foreground_weight > 0:
            weight = 1.0 + cfg.foreground_weight * ((enc.background_m - x) > 0.005).float()
        recon = (weight * (dec(state) - target) ** 2).mean()
        aux = torch.zeros(())
        if aux_head is not None:
            aux = ((aux_head(state) - torch.as_tensor(aux_target[idx])) ** 2).mean()
        return recon, aux

    log_path = out / "train_log.jsonl"
    history = []
    t0 = time.perf_counter()
    bar = tqdm(range(1, cfg.steps + 1), desc="train encoder", unit="step", mininterval=1.0)
    with log_path.open("w") as log:
        for step in bar:
            idx = rng.choice(train_idx, size=min(cfg.batch_size, len(train_idx)), replace=False)
            recon, aux = losses(idx)
            loss = recon + cfg.aux_weight * aux
            opt.zero_grad()
            loss.backward()
            opt.step()
            if step % cfg.log_every == 0 or step == cfg.steps:
                row = {
                    "step": step,
                    "train_recon": recon.item(),
                    "train_aux": aux.item(),
                    "wall_s": time.perf_counter() - t0,
                }
                if len(val_idx):
                    with torch.no_grad():
                        v_idx = val_idx[:: max(1, len(val_idx) // 512)]
                        v_recon, v_aux = losses(v_idx)
                    row |= {"val_recon": float(v_recon), "val_aux": float(v_aux)}
                history.append(row)
                log.write(json.dumps(row) + "\n")
                log.flush()
                bar.set_postfix(recon=f"{row['train_recon']:.4f}")
    enc.eval()
    extra = {
        "training": {
            "dataset_root": str(Path(cfg.dataset.root).resolve()),
            "config": asdict(cfg),
            "final": history[-1],
            "versions": versions(),
            "frames_train": int(len(train_idx)),
            "frames_val": int(len(val_idx)),
        }
    }
    enc.save_pretrained(out, extra=extra)
    _plot(history, out / "loss.png")
    print(
        f"wrote encoder to {out} (final train recon {history[-1]['train_recon']:.4f}"
        + (f", val {history[-1]['val_recon']:.4f})" if "val_recon" in history[-1] else ")")
    )
    return history[-1]


def _plot(history: list[dict], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    steps = [h["step"] for h in history]
    fig, ax = plt.subplots(figsize=(6, 3.5))
    ax.plot(steps, [h["train_recon"] for h in history], label="train reconstruction")
    if "val_recon" in history[0]:
        ax.plot(steps, [h["val_recon"] for h in history], label="val reconstruction")
    if any(h["train_aux"] for h in history):
        ax.plot(steps, [h["train_aux"] for h in history], label="train aux (heatmap)")
    ax.set_xlabel("step")
    ax.set_ylabel("MSE (normalised)")
    ax.set_yscale("log")
    ax.legend()
    ax.set_title("depth encoder training")
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    return run_cli(TrainEncoderConfig, train_encoder, "grasp-mars-train-encoder", argv)


if __name__ == "__main__":
    raise SystemExit(main())
