"""Offline training of MARS on an encoded dataset: batches of action chunks, the loss, the
latent bounds computed at the end. Driven by :mod:`grasp_mars.training` (``grasp-mars-train``)."""

from __future__ import annotations

import numpy as np
import torch

from grasp_mars.data import features as F
from grasp_mars.data.chunks import Chunks, load_chunks
from grasp_mars.policies.mars.configuration_mars import MarsConfig
from grasp_mars.policies.mars.modeling_mars import MarsPolicy, transition_scale


def encoder_state_frames(chunks: Chunks, mode: str) -> np.ndarray:
    """Frame indices ``(N, n)`` of the states that condition the encoder.

    ``sequence``: the state before each of the c waypoints (padding repeats the last executed
    one) and the next observation (the last executed state when the round ended there);
    ``endpoints``: s_t and s_{t+c}; ``start``: s_t."""
    filled = chunks.frames.copy()
    filled[:, 0] = np.where(filled[:, 0] < 0, chunks.start, filled[:, 0])
    for k in range(1, filled.shape[1]):
        filled[:, k] = np.where(filled[:, k] < 0, filled[:, k - 1], filled[:, k])
    nxt = np.where(chunks.next_start >= 0, chunks.next_start, filled[:, -1])
    if mode == "sequence":
        return np.concatenate([filled, nxt[:, None]], axis=1)
    if mode == "endpoints":
        return np.stack([chunks.start, nxt], axis=1)
    return chunks.start[:, None]


class MarsData:
    """A dataset's chunks and states as tensors; ``batch(idx)`` is MarsPolicy.forward's input."""

    def __init__(self, chunks: Chunks, states: np.ndarray, config: MarsConfig, device="cpu"):
        if states.shape[1] != config.state_dim:
            raise ValueError(
                f"observation.state has {states.shape[1]} dims, the model expects "
                f"{config.state_dim}; set --policy.state_dim"
            )
        if not np.all(np.isfinite(states)):
            raise ValueError("observation.state has NaN or infinite values")
        self.chunks = chunks
        self.device = device
        self.states = torch.as_tensor(states, dtype=torch.float32, device=device)
        t = lambda a, dt=torch.float32: torch.as_tensor(a, dtype=dt, device=device)  # noqa: E731
        self.actions = t(chunks.actions)
        self.mask = t(chunks.mask, torch.bool)
        self.start = t(chunks.start, torch.long)
        self.next = t(np.where(chunks.next_start >= 0, chunks.next_start, chunks.start), torch.long)
        self.has_next = t(chunks.next_start >= 0, torch.bool)
        self.cond = t(encoder_state_frames(chunks, config.encoder_states), torch.long)

    def __len__(self) -> int:
        return len(self.chunks)

    def batch(self, idx) -> dict[str, torch.Tensor]:
        idx = torch.as_tensor(idx, dtype=torch.long, device=self.device)
        return {
            "action": self.actions[idx],
            "action_mask": self.mask[idx],
            "cond_states": self.states[self.cond[idx]],
            "state": self.states[self.start[idx]],
            "next_state": self.states[self.next[idx]],
            "has_next": self.has_next[idx],
        }


def load_mars_data(root: str, config: MarsConfig, device: str = "cpu") -> MarsData:
    chunks, cols = load_chunks(root, (F.STATE,))
    return MarsData(chunks, cols[F.STATE].astype(np.float32), config, device)


@torch.no_grad()
def encode_latents(
    policy: MarsPolicy, data: MarsData, idx: np.ndarray, sample: bool, seed: int = 0
) -> tuple[np.ndarray, np.ndarray]:
    """Latents (mean, or a sample with ``seed``) and v of chunks ``idx``."""
    gen = torch.Generator(device=data.device).manual_seed(seed)
    zs, vs = [], []
    for part in np.array_split(np.asarray(idx), max(1, len(idx) // 1024)):
        b = data.batch(part)
        v = transition_scale(b["action"], b["action_mask"], policy.config.scale_bound)
        mean, log_std = policy.encode(
            b["action"], b["action_mask"], b["cond_states"], v if policy.config.use_scale else None
        )
        if sample:
            mean = mean + torch.randn(mean.shape, generator=gen, device=mean.device) * log_std.exp()
        zs.append(mean.cpu().numpy())
        vs.append(v.cpu().numpy())
    return np.concatenate(zs), np.concatenate(vs)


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
        a = self.data.actions[torch.as_tensor(self.train_idx, device=device)]
        m = self.data.mask[torch.as_tensor(self.train_idx, device=device)].unsqueeze(-1).float()
        n = m.sum(0).clamp_min(1.0)
        a_mean = (a * m).sum(0) / n
        a_var = ((a - a_mean) ** 2 * m).sum(0) / n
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
