"""Record one round of the cell as LeRobot frames, with intermittent-control semantics.

Frame ``t`` is one executed waypoint: its observation is the cell's state *before* the waypoint
runs (depth rendered with the arm hidden, at every frame), ``action`` is that waypoint's
normalised hand target, ``next.*`` what followed.

Intervals (``IntervalConfig``)
------------------------------
* ``fixed``: every interaction executes ``max`` waypoints of its sequence (16 by default); the
  arm parks at the observe pose before each observation (a camera that needs the arm out of
  the way). A round has ``interactions`` interactions.
* ``random``: after each observation the next one arrives after ``j ~ U{1..max}`` waypoints and
  its sequence replaces what was left of the old one (the paper's execution flags: the rest is
  never executed and never recorded). Observations arrive wherever the arm is (a link that
  drops out, not a camera park); only the round's first observation is taken at the observe
  pose. A round executes ``interactions * 16`` waypoints in all. ``interaction_index`` tells
  which sequence each executed action came from, ``waypoint_index`` its place in it.

A round also ends when the table is clear. ``next.done`` is True on its last frame;
``next.success`` on the frame where a grasp was judged successful.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from grasp_mars.cell import GraspCell
from grasp_mars.constants import HORIZON
from grasp_mars.data import features as F
from grasp_mars.evaluation.rollout import round_rngs
from grasp_mars.reward import RewardConfig, frame_rewards

INTERVAL_KINDS = ("fixed", "random")


@dataclass
class IntervalConfig:
    """When the next observation reaches the policy."""

    kind: str = "fixed"
    """fixed (every `max` waypoints, arm parked to observe) | random (after U{1..max})."""
    max: int = HORIZON
    """Longest interval in waypoints, 1-16 (the sequence length is 16)."""

    def validate(self) -> None:
        if self.kind not in INTERVAL_KINDS:
            raise ValueError(f"interval.kind must be one of {INTERVAL_KINDS}, got {self.kind!r}")
        if not 1 <= self.max <= HORIZON:
            raise ValueError(f"interval.max must be in 1..{HORIZON}, got {self.max}")


@dataclass
class RoundRecord:
    """One recorded round: ``frames`` ready for ``LeRobotDataset.add_frame`` (minus task)."""

    index: int
    frames: list[dict[str, np.ndarray]] = field(default_factory=list)
    attempts: int = 0
    successes: int = 0
    removed: int = 0
    lost: int = 0
    objects: int = 0
    interactions: int = 0

    def summary(self) -> dict:
        return {k: v for k, v in self.__dict__.items() if k != "frames"} | {
            "frames": len(self.frames)
        }


def _state(cell: GraspCell, fresh: bool, depth: np.ndarray | None = None) -> dict:
    return {
        F.DEPTH: (cell.render() if depth is None else depth).astype(np.float32),
        F.SIM_TIME: np.array([cell.world.sim_time_s], dtype=np.float32),
        F.FRESH: np.array([fresh], dtype=bool),
        F.EE_POS: cell.robot.tcp_position_world().astype(np.float32),
        F.JOINT_POS: cell.robot.arm_q_rad().astype(np.float32),
        F.GRIPPER: np.array([cell.robot.gripper_closure()], dtype=np.float32),
        F.ENV_STATE: cell.environment_state(),
    }


def record_round(
    cell: GraspCell,
    policy,
    seed: int,
    index: int,
    interval: IntervalConfig,
    reward: RewardConfig | None = None,
) -> RoundRecord:
    """Run round ``index`` of a run seeded ``seed`` and return its frames."""
    interval.validate()
    scene_rng, policy_rng, interval_rng = round_rngs(seed, index, 3)
    cell.reset(scene_rng)
    policy.reset(policy_rng)
    rec = RoundRecord(index=index, objects=cell.objects_at_start)
    fixed = interval.kind == "fixed"
    budget = cell.config.interactions * HORIZON  # waypoints, for random intervals
    executed_total = 0
    while cell.scene.objects:
        if fixed and rec.interactions >= cell.config.interactions:
            break
        if not fixed and executed_total >= budget:
            break
        obs, observe_s = cell.observe(move=fixed or rec.interactions == 0)
        out = policy.select_sequence(obs)
        seq, policy_mask = out if isinstance(out, tuple) else (out, None)
        j = interval.max if fixed else int(interval_rng.integers(1, interval.max + 1))
        if not fixed:
            j = min(j, budget - executed_total)
        mask = np.arange(HORIZON) < j
        if policy_mask is not None:
            mask &= policy_mask
        executed = np.flatnonzero(mask)
        states = [_state(cell, fresh=True, depth=obs.depth_m)]
        success_at: list[int] = []

        def on_waypoint(
            i: int,
            success: bool,
            mask=mask,
            executed=executed,
            states=states,
            success_at=success_at,
        ) -> None:
            if success and not success_at:
                success_at.append(i)
            if mask[i] and i != executed[-1]:  # the state before the next executed waypoint
                states.append(_state(cell, fresh=False))

        # the next observation cuts the sequence after waypoint j: no hold for the rest
        res = cell.execute(
            seq,
            mask,
            observe_s=observe_s,
            on_waypoint=on_waypoint,
            interrupted=not fixed or j < HORIZON,
        )
        succ_k = int(np.searchsorted(executed, success_at[0])) if success_at else None
        r = frame_rewards(seq[executed], succ_k, len(res.removed), len(res.lost), reward)
        for k, i in enumerate(executed):
            rec.frames.append(
                states[k]
                | {
                    F.ACTION: np.asarray(seq[i], dtype=np.float32),
                    F.REWARD: np.array([r[k]], dtype=np.float32),
                    F.DONE: np.array([False]),
                    F.SUCCESS: np.array([succ_k == k]),
                    F.INTERACTION_INDEX: np.array([rec.interactions], dtype=np.int64),
                    F.WAYPOINT_INDEX: np.array([i], dtype=np.int64),
                }
            )
        executed_total += len(executed)
        rec.interactions += 1
        rec.attempts += res.attempted
        rec.successes += res.success
        rec.removed += len(res.removed)
        rec.lost += len(res.lost)
    if rec.frames:
        rec.frames[-1][F.DONE] = np.array([True])
    return rec
