"""Interactions of a grasp_mars dataset as fixed-size action chunks and RL transitions.

An interaction is what followed one fresh observation: the frames with the same
``episode_index`` and ``interaction_index``. Its executed waypoints are placed at their
``waypoint_index`` in a ``(HORIZON, 3)`` chunk of hand targets, beside its ``(HORIZON,)`` yaws
and gripper commands; waypoints that were never executed (a random
interval cut the sequence, or the policy masked them) are padding, ``mask`` False, zeros.

Per chunk ``i``:

* ``start[i]``: frame of the fresh observation s_t;
* ``next_start[i]``: frame of the next fresh observation s_{t+c} in the same round, -1 after the
  round's last interaction (``done[i]`` True, there is no next observation);
* ``frames[i, k]``: frame of waypoint ``k`` (the state before it ran), -1 for padding;
* ``reward[i]``: the interaction's summed ``next.reward``; ``success[i]``: a grasp succeeded.

Or, with ``segments="plan"`` (:func:`plan_columns`), one chunk per **plan** of the recording
policy: its 16 executed waypoints in a row, from the frame where it starts, whatever
observations came in between. The phase-aware scripted policies
(:class:`~grasp_mars.policies.scripted.PlanFollower`) run their 4-phase plans back to back, so
under random intervals a plan spans observations; its first frame carries the state there (every
frame of our datasets has its depth and its embedding). Under the fixed protocol a plan is an
interaction.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from grasp_mars.constants import (
    ACTION_DIM,
    HAND_DIM,
    HORIZON,
    ROBOT_STATE_DIM,
    YAW_INDEX,
)
from grasp_mars.data import features as F
from grasp_mars.data.loading import read_columns, read_info, require_feature

CHUNK_KEYS = [
    F.ACTION,
    F.FRESH,
    F.REWARD,
    F.DONE,
    F.SUCCESS,
    F.INTERACTION_INDEX,
    F.WAYPOINT_INDEX,
    "episode_index",
]


@dataclass
class Chunks:
    start: np.ndarray
    next_start: np.ndarray
    episode: np.ndarray
    actions: np.ndarray
    """``(N, 16, 3)`` hand targets."""
    yaw: np.ndarray
    """``(N, 16)`` normalised yaws."""
    gripper: np.ndarray
    """``(N, 16)`` gripper commands (> 0 closed)."""
    mask: np.ndarray
    frames: np.ndarray
    reward: np.ndarray
    done: np.ndarray
    success: np.ndarray

    def __len__(self) -> int:
        return len(self.start)

    def waypoints(self, dim: int = ACTION_DIM) -> np.ndarray:
        """``(N, 16, dim)`` recorded waypoints: the hand targets (``dim`` 3), the hand targets
        and the gripper command (``dim`` 4, a fixed wrist's) or the dataset's whole action
        (``dim`` 5: hand, yaw, gripper)."""
        from grasp_mars.control.action_space import waypoint_columns

        columns = waypoint_columns(dim)
        if dim == HAND_DIM:
            return self.actions
        full = np.concatenate([self.actions, self.yaw[..., None], self.gripper[..., None]], -1)
        return full[..., columns]

    def closed_at_end(self) -> np.ndarray:
        """``(N,)`` whether the gripper's command is closed after each chunk's last executed
        waypoint: the next observation then finds a grasp in progress."""
        last = HORIZON - 1 - np.argmax(self.mask[:, ::-1], axis=1)
        return self.gripper[np.arange(len(self)), last] > 0

    def subset(self, idx: np.ndarray) -> Chunks:
        return Chunks(**{k: v[idx] for k, v in self.__dict__.items()})

    def split_by_episode(self, val_fraction: float) -> tuple[np.ndarray, np.ndarray]:
        """Chunk indices of the first and of the last ``val_fraction`` of episodes."""
        return split_by_episode(self.episode, val_fraction)


def split_by_episode(episode: np.ndarray, val_fraction: float) -> tuple[np.ndarray, np.ndarray]:
    """Indices of the items whose episode is among the first, and among the last
    ``val_fraction`` (at least one when > 0 and there are two or more), of the episodes."""
    eps = np.unique(episode)
    n_val = int(round(val_fraction * len(eps))) if len(eps) > 1 else 0
    if val_fraction > 0 and len(eps) > 1:
        n_val = max(1, n_val)
    val = np.isin(episode, eps[len(eps) - n_val :]) if n_val else np.zeros(len(episode), bool)
    return np.flatnonzero(~val), np.flatnonzero(val)


SEGMENTS = ("interaction", "plan")
"""What one chunk is (``load_chunks(segments=...)``)."""


def plan_columns(cols: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """``cols`` re-indexed so that every 16 executed waypoints in a row of a round, from its
    first frame, are one "interaction" (a plan of the recording policy) starting at a "fresh"
    frame. ValueError unless every plan's gripper commands are the 4-phase schedule's (a
    dataset recorded by the phase-aware scripted policies)."""
    from grasp_mars.control.action_space import schedule_commands

    ep = cols["episode_index"].reshape(-1).astype(np.int64)
    n = len(ep)
    first = np.r_[0, np.flatnonzero(ep[1:] != ep[:-1]) + 1]
    pos = np.arange(n) - np.repeat(first, np.diff(np.r_[first, n]))
    way = pos % HORIZON
    closed = cols[F.ACTION][:, -1] > 0
    if np.any(closed != (schedule_commands()[way] > 0)):
        raise ValueError(
            "plan chunks need whole 4-phase plans back to back (a dataset recorded by "
            "grasp-mars-generate's random policy); this dataset's gripper commands are not"
        )
    return cols | {
        F.INTERACTION_INDEX: pos // HORIZON,
        F.WAYPOINT_INDEX: way,
        F.FRESH: way == 0,
    }


def build_chunks(cols: dict[str, np.ndarray]) -> Chunks:
    """Chunks from whole columns in frame order (``read_columns`` of ``CHUNK_KEYS``)."""
    ep = cols["episode_index"].reshape(-1).astype(np.int64)
    inter = cols[F.INTERACTION_INDEX].reshape(-1).astype(np.int64)
    way = cols[F.WAYPOINT_INDEX].reshape(-1).astype(np.int64)
    fresh = cols[F.FRESH].reshape(-1).astype(bool)
    n = len(ep)
    if n == 0:
        raise ValueError("dataset has no frames")
    if np.any((way < 0) | (way >= HORIZON)):
        raise ValueError(f"waypoint_index outside 0..{HORIZON - 1}")
    new = np.ones(n, bool)
    new[1:] = (ep[1:] != ep[:-1]) | (inter[1:] != inter[:-1])
    starts = np.flatnonzero(new)
    if not np.all(fresh[starts]):
        raise ValueError("an interaction does not start at a fresh observation")
    chunk_of = np.cumsum(new) - 1
    m = len(starts)
    frames = np.full((m, HORIZON), -1, dtype=np.int64)
    frames[chunk_of, way] = np.arange(n)
    mask = frames >= 0
    action = cols[F.ACTION].astype(np.float32)
    if action.shape[1:] != (ACTION_DIM,):
        raise ValueError(f"action has shape {action.shape[1:]}, expected ({ACTION_DIM},)")
    actions = np.zeros((m, HORIZON, HAND_DIM), dtype=np.float32)
    actions[chunk_of, way] = action[:, :HAND_DIM]
    yaw = np.zeros((m, HORIZON), dtype=np.float32)
    yaw[chunk_of, way] = action[:, YAW_INDEX]
    gripper = np.zeros((m, HORIZON), dtype=np.float32)
    gripper[chunk_of, way] = action[:, -1]
    reward = np.zeros(m, dtype=np.float64)
    np.add.at(reward, chunk_of, cols[F.REWARD].reshape(-1).astype(np.float64))
    success = np.zeros(m, bool)
    np.logical_or.at(success, chunk_of, cols[F.SUCCESS].reshape(-1).astype(bool))
    chunk_ep = ep[starts]
    last_of_round = np.ones(m, bool)
    last_of_round[:-1] = chunk_ep[1:] != chunk_ep[:-1]
    next_start = np.full(m, -1, dtype=np.int64)
    next_start[:-1] = np.where(last_of_round[:-1], -1, starts[1:])
    return Chunks(
        start=starts,
        next_start=next_start,
        episode=chunk_ep,
        actions=actions,
        yaw=yaw,
        gripper=gripper,
        mask=mask,
        frames=frames,
        reward=reward.astype(np.float32),
        done=last_of_round,
        success=success,
    )


def input_states(cols: dict[str, np.ndarray], robot_state: bool, yaw: bool = True) -> np.ndarray:
    """A policy's flat input state per frame: the embedding ``observation.environment_state``,
    followed by the robot's own ``observation.state`` (hand x, y, z, yaw and gripper width; a
    fixed-wrist model, ``yaw`` False, reads it without the yaw) when ``robot_state``;
    float32."""
    from grasp_mars.control.action_space import state_columns

    s = cols[F.ENV_STATE].astype(np.float32)
    if not robot_state:
        return s
    robot = cols[F.STATE].astype(np.float32).reshape(len(s), -1)
    if robot.shape[1] != ROBOT_STATE_DIM:
        raise ValueError(f"{F.STATE} has {robot.shape[1]} dims, expected {ROBOT_STATE_DIM}")
    return np.concatenate([s, robot[:, state_columns(yaw)]], axis=1)


def load_chunks(
    root: str | Path, extra_keys: tuple[str, ...] = (F.ENV_STATE,), segments: str = "interaction"
) -> tuple[Chunks, dict]:
    """Chunks of dataset ``root`` (one per interaction, or per plan: ``segments``), and every
    column read (``CHUNK_KEYS`` and ``extra_keys``, the states by default, which must exist)."""
    if segments not in SEGMENTS:
        raise ValueError(f"segments must be one of {SEGMENTS}, got {segments!r}")
    info = read_info(root)
    for key in extra_keys:
        if key == F.ENV_STATE and key not in info["features"]:
            raise ValueError(
                f"dataset {root} has no {F.ENV_STATE!r}; run grasp-mars-encode on it first"
            )
        require_feature(info, key, root)
    cols = read_columns(root, CHUNK_KEYS + list(extra_keys))
    if segments == "plan":
        cols = plan_columns(cols)
    return build_chunks(cols), cols
