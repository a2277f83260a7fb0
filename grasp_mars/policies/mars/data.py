"""A dataset's action chunks and states as MARS reads them (``MarsData.batch`` is
``MarsPolicy.forward``'s input), and the latents of recorded chunks: shared by MARS training,
the latent action head's behaviour-cloning targets and the MARS analysis."""

from __future__ import annotations

import numpy as np
import torch

from grasp_mars.data import features as F
from grasp_mars.data.chunks import Chunks, input_states, load_chunks
from grasp_mars.policies.mars.configuration_mars import MarsConfig
from grasp_mars.policies.mars.modeling_mars import MarsPolicy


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
        if states.shape[1] != config.input_dim:
            robot = " (with observation.state appended)" if config.robot_state else ""
            raise ValueError(
                f"the states have {states.shape[1]} dims, the model expects "
                f"{config.input_dim}{robot}; set --policy.state_dim"
            )
        if not np.all(np.isfinite(states)):
            raise ValueError("observation.environment_state has NaN or infinite values")
        self.chunks = chunks
        self.device = device
        self.states = torch.as_tensor(states, dtype=torch.float32, device=device)
        t = lambda a, dt=torch.float32: torch.as_tensor(a, dtype=dt, device=device)  # noqa: E731
        self.actions = t(chunks.waypoints(config.action_dim))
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
    keys = (F.ENV_STATE, F.STATE) if config.robot_state else (F.ENV_STATE,)
    chunks, cols = load_chunks(root, keys, config.segments)
    return MarsData(chunks, input_states(cols, config.robot_state, config.yaw), config, device)


def encode_latents(
    policy: MarsPolicy, data: MarsData, idx: np.ndarray, sample: bool, seed: int = 0
) -> tuple[np.ndarray, np.ndarray]:
    """Latents (mean, or a sample with ``seed``) and v of chunks ``idx``, in parts of about
    1,024 (:meth:`MarsPolicy.encode_latents`)."""
    gen = torch.Generator(device=data.device).manual_seed(seed) if sample else None
    zs, vs = [], []
    for part in np.array_split(np.asarray(idx), max(1, len(idx) // 1024)):
        b = data.batch(part)
        z, v = policy.encode_latents(b["action"], b["action_mask"], b["cond_states"], gen)
        zs.append(z.cpu().numpy())
        vs.append(v.cpu().numpy())
    return np.concatenate(zs), np.concatenate(vs)
