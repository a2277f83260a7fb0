"""What the round loop knows that a stateful policy needs, for policies that meet the round only
through observations (a gymnasium environment, :mod:`grasp_mars.envs`).

``grasp-mars-eval`` tells a policy when a round starts (``reset`` with the round's generator)
and how each interaction went (``feedback``). lerobot's evaluator does neither: it resets a
policy once per batch and passes only observations. The ``grasp_cell`` environment therefore
carries the same facts in ``environment_state``, the context vector of :data:`CONTEXT_NAMES`,
and :class:`GraspMemory` keeps a round's failed grasps on either side.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from grasp_mars.constants import YAW_INDEX
from grasp_mars.control.action_space import normalised_to_yaw

MAX_FAILED = 32
"""Failed grasps the context carries (the most recent ones)."""
CONTEXT_NAMES = (
    ["new_round", "policy_seed_high", "policy_seed_low", "waypoints_ran", "gripper_closed"]
    + ["failed_count"]
    + [f"failed{k}_{c}" for k in range(MAX_FAILED) for c in ("x", "y", "yaw")]
)
"""1 on a round's first observation; the round's policy seed in two 16-bit halves (exact in
float32; what ``grasp-mars-eval`` seeds a learned policy's draws with); the waypoints the last
sequence ran; the gripper's commanded state (1 closed); how many grasps of this round closed and
lost their object, and the most recent ``MAX_FAILED`` of them (world x, y in m, yaw in rad),
zero-padded."""
CONTEXT_DIM = len(CONTEXT_NAMES)
_HEAD = 6


class GraspMemory:
    """The grasps a round's policy closed on and lost (``--policy.failure_memory``): from each
    interaction's record, a close starts a grasp at the commanded point and yaw; a success ends
    it well; the gripper opening, or another close, before any success ends it as a failure.
    ``failed`` is ``(n, 3)``: world x, y (m) and yaw (rad) of each failed grasp."""

    def __init__(self):
        self.clear()

    def clear(self) -> None:
        self._failed: list[np.ndarray] = []
        self._pending: np.ndarray | None = None

    @property
    def failed(self) -> np.ndarray:
        return np.asarray(self._failed, dtype=np.float32).reshape(-1, 3)

    def update(self, result) -> None:
        rec = result.record
        for i in np.flatnonzero(rec.valid):
            if rec.gripper_stop[i] and rec.gripper_closed[i]:  # a close: a new grasp
                if self._pending is not None:
                    self._failed.append(self._pending)
                yaw = float(normalised_to_yaw(rec.target_norm[i, YAW_INDEX]))
                self._pending = np.r_[rec.commanded_world_m[i, :2], yaw]
            if result.success_at is not None and i == result.success_at:
                self._pending = None
            if not rec.gripper_closed[i] and self._pending is not None:  # opened on nothing
                self._failed.append(self._pending)
                self._pending = None


@dataclass
class Context:
    new_round: bool
    policy_seed: int
    waypoints_ran: int
    gripper_closed: bool
    failed: np.ndarray
    """``(n, 3)`` float32."""


def make_context(
    new_round: bool, policy_seed: int, waypoints_ran: int, gripper_closed: bool, failed
) -> np.ndarray:
    """The ``(CONTEXT_DIM,)`` float32 vector of these facts."""
    if not 0 <= policy_seed < 2**32:
        raise ValueError(f"a policy seed is in [0, 2**32), got {policy_seed}")
    failed = np.asarray(failed, dtype=np.float32).reshape(-1, 3)[-MAX_FAILED:]
    c = np.zeros(CONTEXT_DIM, dtype=np.float32)
    c[:_HEAD] = [
        float(new_round),
        policy_seed // 65536,
        policy_seed % 65536,
        waypoints_ran,
        float(gripper_closed),
        len(failed),
    ]
    c[_HEAD : _HEAD + failed.size] = failed.reshape(-1)
    return c


def read_context(c) -> Context:
    """The facts of a context vector (:func:`make_context`)."""
    c = np.asarray(c, dtype=np.float32).reshape(-1)
    if c.shape != (CONTEXT_DIM,):
        raise ValueError(f"a context vector has {CONTEXT_DIM} values, got {c.shape[0]}")
    n = min(int(c[5]), MAX_FAILED)
    return Context(
        new_round=bool(c[0] > 0.5),
        policy_seed=int(c[1]) * 65536 + int(c[2]),
        waypoints_ran=int(c[3]),
        gripper_closed=bool(c[4] > 0.5),
        failed=c[_HEAD : _HEAD + 3 * n].reshape(n, 3).copy(),
    )
