"""Offline TD3-BC training on an encoded dataset: frame or interaction transitions with the
action head's BC targets, one update per step. Driven by :mod:`grasp_mars.training`
(``grasp-mars-train --policy.type=...``)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from grasp_mars.constants import HAND_DIM
from grasp_mars.data import features as F
from grasp_mars.data.chunks import Chunks, input_states, load_chunks, split_by_episode
from grasp_mars.data.loading import read_columns, require_finite
from grasp_mars.perception.encoded import dataset_encoder
from grasp_mars.policies.td3bc.configuration_td3bc import TD3BCConfig
from grasp_mars.policies.td3bc.core import TD3BC
from grasp_mars.policies.td3bc.heads import ActionHead
from grasp_mars.policies.td3bc.modeling_td3bc import POLICY_CLASSES, TD3BCPolicy


@dataclass
class Transitions:
    """``(N, ...)`` arrays: state and next-state frame indices, actions in [-1, 1], rewards,
    done flags, episode of each transition, an optional BC mask over action dims, and whether
    the gripper's command is closed at the next state (a grasp still in progress)."""

    state: np.ndarray
    next_state: np.ndarray
    action: np.ndarray
    reward: np.ndarray
    done: np.ndarray
    episode: np.ndarray
    bc_mask: np.ndarray | None = None
    holding: np.ndarray | None = None

    def hold_returns(self) -> np.ndarray:
        """``(N,)`` rewards where a transition whose next state finds the gripper closed also
        takes the next transition's (recursively, within the round): each grasp's recorded
        outcome. Transitions must be in recorded order (both builders here keep it)."""
        if self.holding is None:
            raise ValueError("these transitions do not say where the gripper is closed")
        out = self.reward.astype(np.float64)
        carry = self.holding & ~self.done
        for i in range(len(out) - 2, -1, -1):
            if carry[i]:
                out[i] += out[i + 1]
        return out.astype(np.float32)


def frame_transitions(cols: dict[str, np.ndarray], dim: int = HAND_DIM) -> Transitions:
    """One transition per executed waypoint: s = the frame's state, s' = the next frame's (the
    same frame at the round's end, where done is True); the action is the hand target (``dim``
    3: the gripper follows the 4-phase commands), the hand target and the gripper command
    (``dim`` 4, a fixed wrist) or the whole action (``dim`` 5)."""
    from grasp_mars.control.action_space import waypoint_columns

    ep = cols["episode_index"].reshape(-1)
    n = len(ep)
    idx = np.arange(n)
    last = np.ones(n, bool)
    last[:-1] = ep[1:] != ep[:-1]
    done = last | cols[F.DONE].reshape(-1).astype(bool)
    nxt = np.where(last, idx, idx + 1)
    return Transitions(
        state=idx,
        next_state=nxt,
        action=cols[F.ACTION][:, waypoint_columns(dim)].astype(np.float32),
        reward=cols[F.REWARD].reshape(-1).astype(np.float32),
        done=done,
        episode=ep,
        holding=cols[F.ACTION][:, -1] > 0,
    )


def interaction_transitions(
    chunks: Chunks, head: ActionHead, states: np.ndarray | None = None
) -> Transitions:
    """One transition per interaction (s at its fresh observation, summed reward, s' at the next
    fresh observation), with ``head``'s BC targets of the executed sequences (``states``: the
    dataset's, which the latent head's MARS encoder reads)."""
    action, bc_mask = head.targets(chunks, states)
    return Transitions(
        state=chunks.start,
        next_state=np.where(chunks.next_start >= 0, chunks.next_start, chunks.start),
        action=action,
        reward=chunks.reward.astype(np.float32),
        done=chunks.done.copy(),
        episode=chunks.episode,
        bc_mask=bc_mask,
        holding=chunks.closed_at_end(),
    )


def policy_states(
    policy: TD3BCPolicy, dataset_root: str, states: np.ndarray, frames: np.ndarray
) -> np.ndarray:
    """The policy's input states ``(len(frames), ...)`` of dataset frames: the encoder's states,
    with the heightmap of each frame's depth appended for a grasp_map policy (read for those
    frames only: the fresh observations, not every waypoint's image)."""
    s = states[frames].astype(np.float32)
    if policy.heightmap is None:
        return s
    depth = read_columns(dataset_root, [F.DEPTH], frames)[F.DEPTH]
    with torch.no_grad():
        hm = [
            policy.heightmap(depth[i : i + 1024]).reshape(len(depth[i : i + 1024]), -1).numpy()
            for i in range(0, len(frames), 1024)
        ]
    return np.concatenate([s, *([np.concatenate(hm)] if hm else [])], axis=1)


class TransitionSampler:
    """Transitions as tensors on the device; ``batch(idx)`` gives TD3BC.train's arguments with
    states normalised by ``normalize`` (once, here: the statistics are fixed, as in sfujim's
    buffer)."""

    def __init__(self, states: np.ndarray, tr: Transitions, normalize, device: str = "cpu"):
        t = lambda a, dt=torch.float32: torch.as_tensor(a, dtype=dt, device=device)  # noqa: E731
        self.device = device
        self.normalize = normalize
        with torch.no_grad():
            self.states = normalize(t(states))
        self.s_idx, self.s2_idx = t(tr.state, torch.long), t(tr.next_state, torch.long)
        self.actions = t(tr.action)
        self.rewards = t(tr.reward).reshape(-1, 1)
        self.not_done = (1.0 - t(tr.done)).reshape(-1, 1)
        self.bc_mask = t(tr.bc_mask, torch.bool) if tr.bc_mask is not None else None

    def batch(self, idx) -> tuple:
        idx = torch.as_tensor(idx, dtype=torch.long, device=self.device)
        return (
            self.states[self.s_idx[idx]],
            self.actions[idx],
            self.states[self.s2_idx[idx]],
            self.rewards[idx],
            self.not_done[idx],
            self.bc_mask[idx] if self.bc_mask is not None else None,
        )


class TD3BCTrainer:
    def __init__(
        self, config: TD3BCConfig, dataset_root: str, batch_size: int, val_fraction: float
    ):
        self.config = config
        self.batch_size = batch_size
        device = config.device or "cpu"
        keys = (F.ENV_STATE, F.STATE) if config.robot_state else (F.ENV_STATE,)
        chunks, cols = load_chunks(dataset_root, keys, config.segments)
        require_finite(dataset_root, {k: cols[k] for k in (*keys, F.ACTION, F.REWARD)})
        if cols[F.ENV_STATE].shape[1] != config.state_dim:
            raise ValueError(
                f"observation.environment_state has {cols[F.ENV_STATE].shape[1]} dims, "
                f"--policy.state_dim is {config.state_dim}"
            )
        policy_class = POLICY_CLASSES[config.type]
        self.policy = policy_class(config, encoder_path=str(dataset_encoder(dataset_root)))
        # after the policy: a mars_td3bc policy takes its waypoints' layout from its MARS model
        states = input_states(cols, config.robot_state, config.reads_yaw)
        if config.transition == "frame":
            tr = frame_transitions(cols, config.waypoint_dim)
        else:
            tr = interaction_transitions(chunks, self.policy.head, states)
        self.grasps = None  # the executed grasps the critic's data values are fitted at
        if config.grasp_map and config.grasp_map_executed and config.transition != "frame":
            poses, gates = self.policy.executed_grasps(chunks, states)
            self.grasps = (poses.to(device), None if gates is None else gates.to(device))
        self.train_idx, self.val_idx = split_by_episode(tr.episode, val_fraction)
        if len(self.train_idx) == 0:
            raise ValueError(f"dataset {dataset_root} has no training transitions")
        s_train = states[tr.state[self.train_idx]]
        self.policy.set_state_normalization(s_train.mean(0), s_train.std(0))
        if self.policy.heightmap is not None:  # only the frames the transitions use
            frames = np.unique(np.concatenate([tr.state, tr.next_state]))
            states = policy_states(self.policy, dataset_root, states, frames)
            tr.state = np.searchsorted(frames, tr.state)
            tr.next_state = np.searchsorted(frames, tr.next_state)
        self.transitions = tr
        self.policy.to(device)
        if config.hold_return:
            tr.reward = tr.hold_returns()
        self.sampler = TransitionSampler(states, tr, self.policy.normalize_state, device)
        self.algo = TD3BC(
            self.policy.actor,
            self.policy.critic,
            actor_lr=config.actor_lr,
            critic_lr=config.critic_lr,
            discount=config.discount,
            tau=config.tau,
            policy_noise=config.policy_noise,
            noise_clip=config.noise_clip,
            policy_freq=config.policy_freq,
            alpha=config.alpha,
        )

    def step(self, rng: np.random.Generator, want_info: bool = True) -> dict:
        self.policy.train()
        idx = rng.choice(
            self.train_idx, size=min(self.batch_size, len(self.train_idx)), replace=False
        )
        batch = self.sampler.batch(idx)
        if self.grasps is None:
            info = self.algo.train(*batch, stats=want_info)
        else:
            i = torch.as_tensor(idx, dtype=torch.long, device=self.sampler.device)
            poses, gates = self.grasps
            with self.policy.critic.executed(
                batch[1], poses[i], None if gates is None else gates[i]
            ):
                info = self.algo.train(*batch, stats=want_info)
        if want_info:
            info["loss"] = info["critic_loss"]
        return info

    @torch.no_grad()
    def validate(self) -> dict:
        if len(self.val_idx) == 0:
            return {}
        self.policy.eval()
        s, a, _, _, _, m = self.sampler.batch(self.val_idx[:4096])
        pi = self.policy.actor(s)
        err = (pi - a) ** 2
        bc = (err * m).sum() / m.sum() if m is not None else err.mean()
        q1 = self.policy.critic(s, a)[0]
        return {
            "val_bc": bc.item(),
            "val_q_data": q1.mean().item(),
            "val_q_policy": self.policy.critic.Q1(s, pi).mean().item(),
        }

    def finalize(self) -> dict:
        return {}

    def save_pretrained(self, path, summary: dict | None = None) -> None:
        self.policy.save_pretrained(path)

    def state_dict(self) -> dict:
        return {"model": self.policy.state_dict(), "algo": self.algo.state_dict()}

    def load_state_dict(self, state: dict) -> None:
        self.policy.load_state_dict(state["model"], strict=True)
        self.algo.load_state_dict(state["algo"])

    def counts(self) -> dict:
        return {
            "transitions_train": int(len(self.train_idx)),
            "transitions_val": int(len(self.val_idx)),
            "transition": self.config.transition,
            "head": self.policy.head.name,
        }
