"""The executor: a ``(16, 3)`` sequence of normalised hand targets -> smooth joint motion.

Targets are mapped to metres (:mod:`grasp_mars.control.action_space`), clipped into the
action volume, solved by batched IK for a top-down hand (warm-started from the previous
solution), chained by ruckig through every waypoint without stopping (except where the gripper
acts), and streamed as joint position commands to a :class:`RobotInterface`. The gripper follows
a schedule keyed by waypoint index. No PyBullet here: the robot is any object with the
interface below (the cell's PyBullet arm, or a fake in tests).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from grasp_mars.constants import (
    ACTION_DIM,
    GRIPPER_CHECK_AFTER,
    GRIPPER_CLOSE_AFTER,
    GRIPPER_OPEN_AFTER,
    HORIZON,
)
from grasp_mars.control.action_space import normalised_to_world
from grasp_mars.control.kinematics import ARM_DOF, ArmKinematics
from grasp_mars.control.trajectory import JointLimits, TrajectoryPlanner
from grasp_mars.timing import Timers

IK_FLAG_RESIDUAL_M = 1e-3
"""A waypoint whose IK residual exceeds this is flagged unreachable."""


class RobotInterface(Protocol):
    """What the executor needs from an arm. Positions in the world frame, metres."""

    dt_s: float
    sim_time_s: float

    def arm_q_rad(self) -> np.ndarray: ...
    def tcp_position_world(self) -> np.ndarray: ...
    def command_arm(self, q_rad: np.ndarray, qd_rad_s: np.ndarray) -> None: ...
    def command_gripper(self, closed: bool) -> None: ...
    def gripper_closure(self) -> float: ...
    def step(self, n: int = 1) -> None: ...


@dataclass
class GripperSchedule:
    """Gripper actions by waypoint index (0-based), default four phases of four waypoints:
    approach (open) 0-3, descend 4-7 then close, lift and carry 8-11, place 12-15 then open."""

    close_after: int = GRIPPER_CLOSE_AFTER
    """Close the gripper once this waypoint is reached (the arm stops there)."""
    check_after: int = GRIPPER_CHECK_AFTER
    """End of the carry, where the grasp outcome is judged."""
    open_after: int = GRIPPER_OPEN_AFTER
    """Open the gripper once this waypoint is reached (the arm stops there)."""
    settle_before_close_s: float = 0.1
    """Sim seconds the arm holds at the grasp waypoint before the fingers start closing."""
    close_s: float = 0.5
    """Sim seconds the arm holds still while the fingers close."""
    open_s: float = 0.3
    """Sim seconds the arm holds still while the fingers open."""

    def validate(self) -> None:
        order = (self.close_after, self.check_after, self.open_after)
        if not 0 <= self.close_after <= self.check_after <= self.open_after < HORIZON:
            raise ValueError(
                "executor.gripper needs 0 <= close_after <= check_after <= open_after <= "
                f"{HORIZON - 1} (waypoint indices of a {HORIZON}-step sequence), got {order}"
            )
        for name in ("settle_before_close_s", "close_s", "open_s"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                raise ValueError(f"executor.gripper.{name} must be >= 0 seconds, got {value}")


@dataclass
class ExecutorConfig:
    limits: JointLimits = field(default_factory=JointLimits)
    gripper: GripperSchedule = field(default_factory=GripperSchedule)
    hold_s_per_waypoint: float = 0.25
    """Sim seconds the arm holds still for each masked-out (invalid) waypoint."""
    record_every_steps: int = 8
    """Record the hand's path every this many physics steps (30 Hz at dt 1/240)."""

    def validate(self) -> None:
        """ValueError naming the flag of a setting no sequence could run with."""
        self.limits.validate()
        self.gripper.validate()
        if not (math.isfinite(self.hold_s_per_waypoint) and self.hold_s_per_waypoint >= 0):
            raise ValueError(
                f"executor.hold_s_per_waypoint must be >= 0 seconds, got {self.hold_s_per_waypoint}"
            )
        if self.record_every_steps < 1:
            raise ValueError(
                f"executor.record_every_steps must be >= 1, got {self.record_every_steps}"
            )


@dataclass
class ExecutionRecord:
    """Per waypoint ``(16, ...)`` arrays, plus the dense hand path. Times are sim seconds."""

    target_norm: np.ndarray  # (16, 3) as given
    commanded_world_m: np.ndarray  # (16, 3) after clipping
    reached_world_m: np.ndarray  # (16, 3) TCP when the waypoint's segment ended
    ik_residual_m: np.ndarray  # (16,)
    clipped: np.ndarray  # (16,) bool: target was outside [-1, 1]^3
    unreachable: np.ndarray  # (16,) bool: IK residual above IK_FLAG_RESIDUAL_M
    valid: np.ndarray  # (16,) bool: executed (mask)
    gripper_closed: np.ndarray  # (16,) bool: gripper command after the waypoint
    gripper_closure: np.ndarray  # (16,) measured closure in [0, 1]
    sim_time_s: np.ndarray  # (16,) when the waypoint was reached (or its hold ended)
    q_rad: np.ndarray  # (16, 6) IK solutions
    start_time_s: float
    end_time_s: float
    motion_s: float  # sim seconds spent on planned motion (not holds)
    segment_motion_s: np.ndarray = field(default_factory=lambda: np.zeros(HORIZON))  # (16,)
    path_time_s: np.ndarray = field(default_factory=lambda: np.zeros(0))
    path_world_m: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))


def validate_sequence(targets: np.ndarray, mask: np.ndarray | None = None) -> np.ndarray:
    """Check a sequence and its mask; return the mask as ``(16,)`` bool. Raises ValueError."""
    if not isinstance(targets, np.ndarray):
        raise ValueError(f"targets must be a numpy array, got {type(targets).__name__}")
    if targets.shape != (HORIZON, ACTION_DIM):
        raise ValueError(f"targets must have shape ({HORIZON}, {ACTION_DIM}), got {targets.shape}")
    if not np.issubdtype(targets.dtype, np.floating):
        raise ValueError(f"targets must be float32 or float64, got dtype {targets.dtype}")
    if not np.all(np.isfinite(targets)):
        raise ValueError("targets contain NaN or infinite values")
    if mask is None:
        return np.ones(HORIZON, dtype=bool)
    mask = np.asarray(mask)
    if mask.shape != (HORIZON,) or mask.dtype != bool:
        raise ValueError(f"mask must be a ({HORIZON},) bool array, got {mask.shape} {mask.dtype}")
    if not mask.any():
        raise ValueError("mask selects no waypoint")
    return mask


class Executor:
    """Turns target sequences into joint commands on ``robot``."""

    def __init__(
        self,
        robot: RobotInterface,
        config: ExecutorConfig | None = None,
        kinematics: ArmKinematics | None = None,
        timers: Timers | None = None,
    ):
        self.robot = robot
        self.config = config or ExecutorConfig()
        self.kin = kinematics or ArmKinematics()
        self.planner = TrajectoryPlanner(ARM_DOF, self.config.limits)
        self.timers = timers or Timers()
        self._q_prev: np.ndarray | None = None
        self._path_t: list[float] = []
        self._path_p: list[np.ndarray] = []

    def reset(self) -> None:
        """Forget the IK warm start (call when the arm was teleported)."""
        self._q_prev = None

    # -- low-level motion ---------------------------------------------------------------
    def _record(self) -> None:
        self._path_t.append(self.robot.sim_time_s)
        self._path_p.append(self.robot.tcp_position_world())

    def _hold(self, seconds: float) -> None:
        q = self.robot.arm_q_rad()
        zero = np.zeros_like(q)
        every = self.config.record_every_steps
        for k in range(int(round(seconds / self.robot.dt_s))):
            self.robot.command_arm(q, zero)
            self.robot.step(1)
            if k % every == every - 1:
                self._record()

    def _follow(self, pos: np.ndarray, vel: np.ndarray) -> None:
        """Stream one joint command per physics step."""
        every = self.config.record_every_steps
        for k in range(len(pos)):
            self.robot.command_arm(pos[k], vel[k])
            self.robot.step(1)
            if k % every == every - 1:
                self._record()

    def move_joints(self, q_goal_rad: np.ndarray, settle_s: float = 0.1) -> float:
        """Jerk-limited joint-space move to ``q_goal_rad`` and a short settle; returns the sim
        seconds it took (used for the observe pose)."""
        t0 = self.robot.sim_time_s
        with self.timers("ruckig"):
            path = self.planner.plan(self.robot.arm_q_rad(), np.asarray(q_goal_rad)[None])
            _, pos, vel, _ = path.sample(self.robot.dt_s)
        self._follow(pos, vel)
        self._hold(settle_s)
        self._q_prev = np.asarray(q_goal_rad, dtype=np.float64)
        return self.robot.sim_time_s - t0

    def take_path(self) -> tuple[np.ndarray, np.ndarray]:
        """The dense hand path recorded since the last call: times ``(N,)``, ``(N, 3)``."""
        t = np.asarray(self._path_t)
        p = np.asarray(self._path_p).reshape(-1, 3)
        self._path_t, self._path_p = [], []
        return t, p

    # -- a whole sequence ---------------------------------------------------------------
    def solve(self, targets_norm: np.ndarray, mask: np.ndarray | None = None):
        """Validate, clip and IK-solve a sequence without moving: returns
        ``(mask, commanded_world (16,3), clipped (16,), IKResult)``."""
        mask = validate_sequence(targets_norm, mask)
        clipped = np.any(np.abs(targets_norm) > 1.0, axis=1)
        commanded = normalised_to_world(np.clip(targets_norm, -1.0, 1.0))
        q_init = self._q_prev if self._q_prev is not None else self.robot.arm_q_rad()
        with self.timers("ik"):
            ik = self.kin.ik(commanded, q_init)
        return mask, commanded, clipped, ik

    def execute(
        self,
        targets_norm: np.ndarray,
        mask: np.ndarray | None = None,
        on_waypoint: Callable[[int], None] | None = None,
        hold_masked: bool = True,
    ) -> ExecutionRecord:
        """Execute one sequence (see module docstring). ``mask (16,)`` marks valid waypoints;
        the arm holds still ``hold_s_per_waypoint`` for each invalid one, unless ``hold_masked``
        is False (an interrupted sequence: the next one takes over at once). ``on_waypoint(i)`` is
        called once waypoint ``i`` (and its gripper action) is done: the cell judges grasps
        there."""
        mask, commanded, clipped, ik = self.solve(targets_norm, mask)
        cfg, sched = self.config, self.config.gripper
        start = self.robot.sim_time_s
        valid_idx = np.flatnonzero(mask)
        stop_at = {sched.close_after, sched.open_after}
        stops = np.array([i in stop_at for i in valid_idx])
        with self.timers("ruckig"):
            path = self.planner.plan(self.robot.arm_q_rad(), ik.q_rad[valid_idx], stop=stops)
        reached = np.full((HORIZON, 3), np.nan)
        times_at = np.zeros(HORIZON)
        grip_cmd = np.zeros(HORIZON, dtype=bool)
        closure = np.zeros(HORIZON)
        closed = self.robot.gripper_closure() > 0.5
        motion_s = 0.0
        segment_s = np.zeros(HORIZON)
        seg = 0
        for i in range(HORIZON):
            if mask[i]:
                with self.timers("ruckig"):
                    pos, vel = path.sample_segment(seg, self.robot.dt_s)
                self._follow(pos, vel)
                segment_s[i] = len(pos) * self.robot.dt_s
                motion_s += segment_s[i]
                seg += 1
            elif hold_masked:
                self._hold(cfg.hold_s_per_waypoint)
            else:
                reached[i] = np.nan
                times_at[i] = self.robot.sim_time_s
                grip_cmd[i] = closed
                closure[i] = self.robot.gripper_closure()
                continue
            if mask[i] and i == sched.close_after:
                self._hold(sched.settle_before_close_s)
                self.robot.command_gripper(True)
                closed = True
                self._hold(sched.close_s)
            elif mask[i] and i == sched.open_after:
                self.robot.command_gripper(False)
                closed = False
                self._hold(sched.open_s)
            reached[i] = self.robot.tcp_position_world()
            times_at[i] = self.robot.sim_time_s
            grip_cmd[i] = closed
            closure[i] = self.robot.gripper_closure()
            if on_waypoint is not None:
                on_waypoint(i)
        self._q_prev = ik.q_rad[valid_idx[-1]].copy()
        path_t, path_p = self.take_path()
        return ExecutionRecord(
            target_norm=np.array(targets_norm, dtype=np.float64),
            commanded_world_m=commanded,
            reached_world_m=reached,
            ik_residual_m=ik.pos_err_m,
            clipped=clipped,
            unreachable=ik.pos_err_m > IK_FLAG_RESIDUAL_M,
            valid=mask,
            gripper_closed=grip_cmd,
            gripper_closure=closure,
            sim_time_s=times_at,
            q_rad=ik.q_rad,
            start_time_s=start,
            end_time_s=self.robot.sim_time_s,
            motion_s=motion_s,
            segment_motion_s=segment_s,
            path_time_s=path_t,
            path_world_m=path_p,
        )
