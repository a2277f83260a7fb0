"""Offline training of MARS on an encoded dataset: batches of action chunks, the loss, the
latent bounds computed at the end. Driven by :mod:`grasp_mars.training` (``grasp-mars-train``)."""

from __future__ import annotations

import numpy as np
import torch

from grasp_mars.policies.mars.configuration_mars import MarsConfig
from grasp_mars.policies.mars.data import encode_latents, load_mars_data
from grasp_mars.policies.mars.modeling_mars import MarsPolicy, masked_action_stats


class MarsTrainer:
    """One optimiser step at a time; the loop in :mod:`grasp_mars.training` does the rest."""

    def __init__(self, config: MarsConfig, dataset_root: str, batch_size: int, val_fraction: float):
        self.config = config
        self.batch_size = batch_size
        device = config.device or "cpu"
        self.data = load_mars_data(dataset_root, config, device)
        self.train_idx, self.val_idx = self.data.chunks.split_by_episode(val_fraction)
        if len(self.train_idx) == 0:
            raise ValueError(f"dataset {dataset_root} has no training chunks")
        self.policy = MarsPolicy(config).to(device)
        train_frames = np.unique(self.data.chunks.frames[self.train_idx])
        train_frames = train_frames[train_frames >= 0]
        s = self.data.states[torch.as_tensor(train_frames, device=device)]
        self.policy.set_state_normalization(s.mean(0), s.std(0))
        idx = torch.as_tensor(self.train_idx, device=device)
        a_mean, a_var = masked_action_stats(self.data.actions[idx], self.data.mask[idx])
        if config.standardize_actions == "global":
            a_var = a_var.mean().expand_as(a_var)
        a_std = a_var.sqrt()
        self.policy.set_action_normalization(a_mean, a_std)
        self.optimizer = torch.optim.Adam(self.policy.parameters(), lr=config.optimizer_lr)

    def step(self, rng: np.random.Generator, want_info: bool = True) -> dict:
        self.policy.train()
        idx = rng.choice(
            self.train_idx, size=min(self.batch_size, len(self.train_idx)), replace=False
        )
        loss, info = self.policy(self.data.batch(idx))
        self.optimizer.zero_grad()
        loss.backward()
        self.optimizer.step()
        return info

    @torch.no_grad()
    def validate(self) -> dict:
        if len(self.val_idx) == 0:
            return {}
        self.policy.eval()
        _, info = self.policy(self.data.batch(self.val_idx[:2048]), sample=False)
        return {f"val_{k}": v for k, v in info.items()}

    def finalize(self) -> dict:
        """Store the latent and v bounds (percentiles of the training chunks)."""
        self.policy.eval()
        z, v = encode_latents(self.policy, self.data, self.train_idx, sample=True)
        lo, hi = self.config.latent_percentiles
        self.policy.set_bounds(
            np.percentile(z, lo, axis=0), np.percentile(z, hi, axis=0),
            np.percentile(v, lo), np.percentile(v, hi),
        )  # fmt: skip
        return {
            "latent_low": self.policy.latent_low.tolist(),
            "latent_high": self.policy.latent_high.tolist(),
            "scale_low": float(self.policy.scale_low),
            "scale_high": float(self.policy.scale_high),
        }

    def save_pretrained(self, path, summary: dict | None = None) -> None:
        self.policy.save_pretrained(path)

    def state_dict(self) -> dict:
        return {"model": self.policy.state_dict(), "optimizer": self.optimizer.state_dict()}

    def load_state_dict(self, state: dict) -> None:
        self.policy.load_state_dict(state["model"], strict=True)
        self.optimizer.load_state_dict(state["optimizer"])

    def counts(self) -> dict:
        return {"chunks_train": int(len(self.train_idx)), "chunks_val": int(len(self.val_idx))}
