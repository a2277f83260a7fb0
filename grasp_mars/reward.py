"""The task reward, defined once, per frame (= per executed waypoint). Pure numpy.

The paper's robot task "encourages policies to maximize the grasping success rate and motion
smoothness". Per executed waypoint ``i`` of an interaction:

    r_i = grasp * [the grasp is judged successful at waypoint i]           (once per grasp)
        + place * [objects that reached the box during this interaction]  (its last waypoint)
        - lost  * [objects knocked out of the workspace]                  (its last waypoint)
        - smooth * || a_i - 2 a_{i-1} + a_{i-2} ||_2                       (i >= 2)

where ``a`` are the normalised hand targets of the *executed* sequence (the gripper command is
not part of the path): the second difference
is the discrete acceleration of the commanded path, so zig-zags and sudden turns cost reward
while straight or gently curving paths cost almost nothing. An interaction's reward is the sum
over the waypoints it executed (what an offline learner stores per transition).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from grasp_mars.constants import HAND_DIM


@dataclass
class RewardConfig:
    """Weights of the per-frame reward."""

    grasp: float = 1.0
    """Reward on the frame where a grasp is judged successful."""
    place: float = 1.0
    """Reward per object that ends in the box, on the interaction's last frame."""
    lost: float = 0.5
    """Penalty per object knocked out of the workspace, on the interaction's last frame."""
    smooth: float = 0.1
    """Weight of the path's second-difference penalty (normalised action units)."""


def frame_rewards(
    actions: np.ndarray,
    success_at: int | None,
    placed: int,
    lost: int,
    config: RewardConfig | None = None,
) -> np.ndarray:
    """Rewards ``(n,)`` for the ``n`` executed waypoints ``actions (n, 4)`` (or their hand
    targets ``(n, 3)``) of one interaction.

    ``success_at``: index (into the executed waypoints) where the grasp was judged successful,
    or None; ``placed`` / ``lost``: objects that reached the box / left the workspace."""
    cfg = config or RewardConfig()
    a = np.asarray(actions, dtype=np.float64)[:, :HAND_DIM]
    n = len(a)
    r = np.zeros(n)
    if n >= 3:
        r[2:] -= cfg.smooth * np.linalg.norm(a[2:] - 2 * a[1:-1] + a[:-2], axis=1)
    if success_at is not None:
        r[success_at] += cfg.grasp
    if n:
        r[-1] += cfg.place * placed - cfg.lost * lost
    return r
