"""Training the depth CNN (``grasp-mars-train-encoder``) on a dataset's depth frames.

    grasp-mars-train-encoder --dataset.root=datasets/random_pile --output_dir=outputs/encoder

Default objective, self-supervised: a depth autoencoder (the 512-d state must reconstruct the
normalised depth image minus the empty-cell background, with pixels of objects weighted
``1 + foreground_weight``). ``--aux_weight`` > 0 adds an auxiliary loss on
``privileged.objects``: a linear head from the state to the probe's object heatmap.
Trained by the one loop of :mod:`grasp_mars.training.loop`: the folder is the encoder
(``config.json``, ``model.safetensors``, ``normalization.json``) plus ``train_config.json``,
``train_log.jsonl``, ``loss.png``, ``train_summary.json`` and ``checkpoints/`` (``--resume``).
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch
from torch import nn

from grasp_mars.data import features as F
from grasp_mars.data.loading import (
    DatasetSpec,
    dataset_camera,
    read_columns,
    read_info,
    require_feature,
)
from grasp_mars.io import UserError
from grasp_mars.perception.encoder import DepthDecoder, DepthEncoder, EncoderConfig
from grasp_mars.perception.probe import ProbeConfig, heatmaps, objects_xy
from grasp_mars.training.loop import LoopConfig, run


@dataclass
class TrainEncoderConfig(LoopConfig):
    """Train the depth encoder."""

    dataset: DatasetSpec = field(default_factory=DatasetSpec)
    encoder: EncoderConfig = field(default_factory=EncoderConfig)
    steps: int = 2000
    """Optimiser steps (a resumed run continues up to this number)."""
    batch_size: int = 64
    """Depth images per step."""
    lr: float = 1e-3
    """Adam learning rate."""
    aux_weight: float = 0.0
    """Weight of the auxiliary object-heatmap loss (0 = purely self-supervised)."""
    frames: str = "all"
    """all (every frame of the dataset) | fresh (only the observations that reached the policy,
    observation.fresh: the images the encoder will encode when acting)."""
    foreground_weight: float = 10.0
    """Extra reconstruction weight on pixels nearer than the background by > 5 mm (needs
    --encoder.subtract_background=true): objects cover a few percent of the image, and an unweighted
    reconstruction spends the state on the table."""


ENCODER_VERSION = 2
"""Bumped when training the same flags on the same data gives another encoder, so a pipeline's
cached encoder is not reused: 2, self-filtered pixels read as the empty cell (``clip_unseen``)
and left out of the background."""


def empty_cell(depth: np.ndarray, far_m: float) -> np.ndarray:
    """``(N, H, W)`` frames -> the ``(H, W)`` depth of the empty cell (table, box and beyond).
    Objects are nearer than the table and cover any one pixel in a minority of frames, so the
    per-pixel 90th percentile is the empty cell. Far-plane pixels (the self filter's, where the
    arm stood) are left out of it where the pixel is seen in other frames; a pixel never seen
    nearer than the far plane (open space beyond the table) is the far plane."""
    seen = np.where(depth < far_m - 1e-3, depth, np.nan)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # all-NaN pixels: open space
        background = np.nanpercentile(seen, 90, axis=0)
    return np.where(np.isnan(background), far_m, background).astype(np.float32)


def load_depth(
    root: str, want_env: bool = False, fresh_only: bool = False
) -> dict[str, np.ndarray]:
    """The depth frames (and episodes, objects) of ``root``; with ``fresh_only`` the fresh
    observations alone."""
    info = read_info(root)
    require_feature(info, F.DEPTH, root)
    keys = [F.DEPTH, "episode_index"] + ([F.OBJECTS] if want_env else [])
    if fresh_only:
        require_feature(info, F.FRESH, root)
        keys.append(F.FRESH)
    cols = read_columns(root, keys)
    if fresh_only:
        keep = cols.pop(F.FRESH)[:, 0].astype(bool)
        cols = {k: v[keep] for k, v in cols.items()}
    if not np.all(np.isfinite(cols[F.DEPTH])):
        raise ValueError(f"dataset {root} has NaN or infinite depth")
    return cols


class EncoderTrainer:
    """The autoencoder objective as a :class:`grasp_mars.training.loop.Trainer`."""

    def __init__(self, cfg: TrainEncoderConfig):
        self.cfg = cfg
        if cfg.frames not in ("all", "fresh"):
            raise ValueError(f"frames must be all or fresh, got {cfg.frames!r}")
        cols = load_depth(
            cfg.dataset.root, want_env=cfg.aux_weight > 0, fresh_only=cfg.frames == "fresh"
        )
        depth, episodes = cols[F.DEPTH], cols["episode_index"]
        if depth.shape[1:] != (cfg.encoder.height, cfg.encoder.width):
            raise ValueError(
                f"dataset depth is {depth.shape[1:]}, encoder expects "
                f"({cfg.encoder.height}, {cfg.encoder.width}); set --encoder.height/width"
            )
        ep_ids = np.unique(episodes)
        n_val = max(1, int(round(cfg.val_fraction * len(ep_ids)))) if len(ep_ids) > 1 else 0
        val_eps = ep_ids[len(ep_ids) - n_val :]
        val = np.isin(episodes, val_eps)
        self.train_idx, self.val_idx = np.flatnonzero(~val), np.flatnonzero(val)

        enc = DepthEncoder(cfg.encoder)
        camera = dataset_camera(cfg.dataset.root)
        enc.set_camera(camera)  # recorded with the weights
        inputs = depth[self.train_idx]
        if cfg.encoder.subtract_background:
            enc.set_background(
                empty_cell(
                    depth[self.train_idx[:: max(1, len(self.train_idx) // 4000)]], camera.far_m
                )
            )
        inputs = enc.relative(torch.as_tensor(inputs)).numpy()
        enc.set_normalization(inputs.mean(), inputs.std())
        self.policy = enc
        self.decoder = DepthDecoder(cfg.encoder)
        self.modules = nn.ModuleList([enc, self.decoder])
        self.aux_head, self.aux_target = None, None
        if cfg.aux_weight > 0:
            pcfg = ProbeConfig()
            self.aux_target = torch.as_tensor(
                heatmaps(objects_xy(cols[F.OBJECTS], pcfg.max_object_z_m), pcfg).astype(np.float32)
            )
            self.aux_head = nn.Linear(cfg.encoder.state_dim, self.aux_target.shape[1])
            self.modules.append(self.aux_head)
        self.optimizer = torch.optim.Adam(self.modules.parameters(), lr=cfg.lr)
        self.depth = torch.as_tensor(depth)

    def losses(self, idx: np.ndarray) -> tuple[torch.Tensor, torch.Tensor]:
        x = self.depth[idx]
        enc = self.policy
        state = enc(x)
        target = enc.preprocess(x)
        weight = 1.0
        if self.cfg.foreground_weight > 0:
            weight = 1.0 + self.cfg.foreground_weight * ((enc.background_m - x) > 0.005).float()
        recon = (weight * (self.decoder(state) - target) ** 2).mean()
        aux = torch.zeros(())
        if self.aux_head is not None:
            aux = ((self.aux_head(state) - self.aux_target[idx]) ** 2).mean()
        return recon, aux

    def step(self, rng: np.random.Generator, want_info: bool = True) -> dict:
        self.modules.train()
        n = min(self.cfg.batch_size, len(self.train_idx))
        idx = rng.choice(self.train_idx, size=n, replace=False)
        recon, aux = self.losses(idx)
        loss = recon + self.cfg.aux_weight * aux
        self.optimizer.zero_grad()
        loss.backward()
        self.optimizer.step()
        if not want_info:
            return {}
        return {"train_recon": recon.item(), "train_aux": aux.item(), "loss": loss.item()}

    @torch.no_grad()
    def validate(self) -> dict:
        if not len(self.val_idx):
            return {}
        v_recon, v_aux = self.losses(self.val_idx[:: max(1, len(self.val_idx) // 512)])
        return {"val_recon": float(v_recon), "val_aux": float(v_aux)}

    def save_pretrained(self, path: Path, summary: dict | None = None) -> None:
        self.policy.eval()
        extra = None
        if summary is not None:
            extra = {
                "training": {
                    "dataset_root": str(Path(self.cfg.dataset.root).resolve()),
                    "config": summary["config"],
                    "final": summary["final"],
                    "versions": summary["versions"],
                    **self.counts(),
                }
            }
        self.policy.save_pretrained(path, extra=extra)

    def state_dict(self) -> dict:
        return {"modules": self.modules.state_dict(), "optimizer": self.optimizer.state_dict()}

    def load_state_dict(self, state: dict) -> None:
        self.modules.load_state_dict(state["modules"], strict=True)
        self.optimizer.load_state_dict(state["optimizer"])

    def finalize(self) -> dict:
        return {}

    def counts(self) -> dict:
        return {"frames_train": int(len(self.train_idx)), "frames_val": int(len(self.val_idx))}


def train_encoder(cfg: TrainEncoderConfig) -> dict:
    if not cfg.dataset.root:
        raise UserError("--dataset.root is required")
    cfg.validate_loop()
    cfg.encoder.validate()
    if cfg.foreground_weight > 0 and not cfg.encoder.subtract_background:
        raise UserError(
            "--foreground_weight > 0 needs --encoder.subtract_background=true "
            "(or pass --foreground_weight=0)"
        )
    summary = run(cfg, lambda: EncoderTrainer(cfg), "encoder")
    final = summary["final"]
    print(
        f"wrote encoder to {Path(cfg.output_dir).resolve()} (final train recon "
        f"{final['train_recon']:.4f}"
        + (f", val {final['val_recon']:.4f})" if "val_recon" in final else ")")
    )
    return final
