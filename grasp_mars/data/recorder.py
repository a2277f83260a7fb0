"""Record one round of the cell as LeRobot frames: an observer of the one round loop
(:func:`grasp_mars.rollout.loop.run_round`, which owns intervals, budgets and limits).

Frame ``t`` is one executed waypoint: its observation is the cell's state *before* the waypoint
runs (depth rendered with the arm hidden, at every frame), ``action`` is that waypoint's
normalised action as executed (hand target, yaw, gripper command; yaw 0 for a fixed wrist),
``yaw_source`` how the policy chose its yaw, ``next.*`` what followed. With random intervals a
sequence cut by the next observation is recorded up to the cut (the paper's execution flags:
the rest never ran); ``interaction_index`` tells which sequence each executed action came
from, ``waypoint_index`` its place in it, ``interval`` how many of that sequence's waypoints
ran before the next observation (a mixed-interval dataset draws each round's interval, named in
the per-round stats). ``next.done`` is True on a round's last frame; ``next.success`` on the frame
where a grasp was judged successful.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from grasp_mars.cell import GraspCell
from grasp_mars.data import features as F
from grasp_mars.data.lerobot_format import depth_image
from grasp_mars.reward import RewardConfig, frame_rewards
from grasp_mars.rollout.loop import IntervalConfig, RoundObserver, run_round
from grasp_mars.rollout.metrics import RoundResult

SUMMARY_KEYS = ("attempts", "successes", "removed", "lost", "objects", "interactions", "interval")
"""What a round's summary (``generate_stats.json``'s ``per_round``) keeps of its result."""


@dataclass
class RoundRecord:
    """One recorded round: ``frames`` ready for ``LeRobotDataset.add_frame`` (minus task)."""

    index: int
    result: RoundResult
    frames: list[dict[str, np.ndarray]] = field(default_factory=list)

    def summary(self) -> dict:
        counts = {k: getattr(self.result, k) for k in SUMMARY_KEYS}
        return {"index": self.index} | counts | {"frames": len(self.frames)}


def _state(cell: GraspCell, fresh: bool, depth: np.ndarray | None = None) -> dict:
    depth = (cell.render() if depth is None else depth).astype(np.float32)
    return {
        F.DEPTH: depth,
        F.DEPTH_VIEW: depth_image(depth),
        F.SIM_TIME: np.array([cell.world.sim_time_s], dtype=np.float32),
        F.FRESH: np.array([fresh], dtype=bool),
        F.EE_POS: cell.robot.tcp_position_world().astype(np.float32),
        F.JOINT_POS: cell.robot.arm_q_rad().astype(np.float32),
        F.GRIPPER: np.array([cell.robot.gripper_closure()], dtype=np.float32),
        F.STATE: cell.robot_state(),
        F.OBJECTS: cell.object_poses(),
    }


class FrameRecorder(RoundObserver):
    """Collects a round's frames as the round loop runs it."""

    def __init__(self, cell: GraspCell, reward: RewardConfig | None = None, policy=None):
        """``policy``: the policy recorded; its optional ``yaw_sources()`` (``(16,)`` indices of
        ``YAW_SOURCES``) says how each waypoint's yaw was chosen, else "policy" (its own)."""
        self.cell = cell
        self.reward = reward
        self.policy = policy
        self.frames: list[dict[str, np.ndarray]] = []
        self.interactions = 0

    def on_sequence(self, obs, seq, mask) -> None:
        self.executed = np.flatnonzero(mask)
        sources = getattr(self.policy, "yaw_sources", None)
        policy_own = F.YAW_SOURCES.index("fixed" if not obs.wrist else "policy")
        self.yaw_sources = sources() if sources is not None else np.full(len(seq), policy_own)
        self.states = [_state(self.cell, fresh=True, depth=obs.depth_m)]
        self.success_at: int | None = None

    def on_waypoint(self, i: int, success: bool) -> None:
        if success and self.success_at is None:
            self.success_at = i
        if i in self.executed and i != self.executed[-1]:  # the state before the next one
            self.states.append(_state(self.cell, fresh=False))

    def on_interaction(self, obs, seq, mask, res) -> None:
        executed = self.executed
        succ_k = (
            int(np.searchsorted(executed, self.success_at)) if self.success_at is not None else None
        )
        r = frame_rewards(seq[executed], succ_k, len(res.removed), len(res.lost), self.reward)
        for k, i in enumerate(executed):
            self.frames.append(
                self.states[k]
                | {
                    F.ACTION: res.record.target_norm[i].astype(np.float32),
                    F.REWARD: np.array([r[k]], dtype=np.float32),
                    F.DONE: np.array([False]),
                    F.SUCCESS: np.array([succ_k == k]),
                    F.INTERACTION_INDEX: np.array([self.interactions], dtype=np.int64),
                    F.INTERVAL: np.array([res.record.cut], dtype=np.int64),
                    F.WAYPOINT_INDEX: np.array([i], dtype=np.int64),
                    F.YAW_SOURCE: np.array([self.yaw_sources[i]], dtype=np.int64),
                }
            )
        self.interactions += 1

    def on_round_end(self, result) -> None:
        if self.frames:
            self.frames[-1][F.DONE] = np.array([True])


def record_round(
    cell: GraspCell,
    policy,
    seed: int,
    index: int,
    interval: IntervalConfig,
    reward: RewardConfig | None = None,
) -> RoundRecord:
    """Run round ``index`` of a dataset seeded ``seed`` (the generation stream) and return its
    frames."""
    recorder = FrameRecorder(cell, reward, policy)
    result = run_round(cell, policy, seed, index, interval, [recorder], stream=None)
    return RoundRecord(index=index, result=result, frames=recorder.frames)
