"""The executor: a ``(16, 5)`` sequence of normalised actions -> smooth joint motion.

Each waypoint is a hand target (x, y, z), the hand's yaw and a gripper command (> 0 closed).
Targets are mapped to metres and radians (:mod:`grasp_mars.control.action_space`), clipped into
the action volume, each yaw turned into the wrist yaw nearest the one before (a parallel jaw's
yaw and yaw + pi are one grasp: :func:`~grasp_mars.control.action_space.unwrap_yaw`), solved by
batched IK for a top-down hand at that yaw (warm-started from the previous solution, its last
joint turned to the yaw), chained by ruckig through all six joints
through every waypoint without stopping, and streamed as joint position commands to a
:class:`RobotInterface`. The gripper acts where its command changes: the arm stops at that
waypoint, closes (or opens) and holds still while the fingers move (:class:`GripperConfig`), at
any index, so a sequence can close at once on an object it is already over.

A sequence cut by the next observation (``cut``: only its first waypoints run) is planned
whole, so the arm passes its last executed waypoint at speed; the next plan starts from that
state (position, velocity and acceleration of the commanded trajectory), so a replacement
neither jerks nor stops the arm. No PyBullet here: the robot is any object with the interface
below (the cell's PyBullet arm, or a fake in tests).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from grasp_mars.constants import ACTION_DIM, HAND_DIM, HORIZON, YAW_INDEX
from grasp_mars.control.action_space import (
    gripper_closed,
    normalised_to_world,
    normalised_to_yaw,
    unwrap_yaw,
)
from grasp_mars.control.kinematics import ARM_DOF, ArmKinematics
from grasp_mars.control.trajectory import JointLimits, TrajectoryPlanner
from grasp_mars.geometry import hand_yaw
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
class GripperConfig:
    """How long the arm holds still while the gripper acts (where its command changes)."""

    settle_before_close_s: float = 0.1
    """Sim seconds the arm holds at the grasp waypoint before the fingers start closing."""
    close_s: float = 0.5
    """Sim seconds the arm holds still while the fingers close."""
    open_s: float = 0.3
    """Sim seconds the arm holds still while the fingers open."""

    def validate(self) -> None:
        for name in ("settle_before_close_s", "close_s", "open_s"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                raise ValueError(f"executor.gripper.{name} must be >= 0 seconds, got {value}")


@dataclass
class ExecutorConfig:
    limits: JointLimits = field(default_factory=JointLimits)
    gripper: GripperConfig = field(default_factory=GripperConfig)
    hold_s_per_waypoint: float = 0.25
    """Sim seconds the arm holds still for each masked-out (invalid) waypoint."""
    record_hz: float = 30.0
    """Rate of the recorded hand path (the jerk metric's and the replays'), in samples per sim
    second; at most the physics rate (--scene.physics_hz)."""

    def validate(self) -> None:
        """ValueError naming the flag of a setting no sequence could run with."""
        self.limits.validate()
        self.gripper.validate()
        if not (math.isfinite(self.hold_s_per_waypoint) and self.hold_s_per_waypoint >= 0):
            raise ValueError(
                f"executor.hold_s_per_waypoint must be >= 0 seconds, got {self.hold_s_per_waypoint}"
            )
        if not (math.isfinite(self.record_hz) and self.record_hz > 0):
            raise ValueError(
                f"executor.record_hz must be > 0 samples a second, got {self.record_hz}"
            )


@dataclass
class ExecutionRecord:
    """Per waypoint ``(16, ...)`` arrays, plus the dense hand path. Times are sim seconds."""

    target_norm: np.ndarray  # (16, 5) as given (yaw 0 for a fixed wrist): hand, yaw, gripper
    commanded_world_m: np.ndarray  # (16, 3) after clipping
    reached_world_m: np.ndarray  # (16, 3) TCP when the waypoint's segment ended
    ik_residual_m: np.ndarray  # (16,)
    clipped: np.ndarray  # (16,) bool: the hand target was outside [-1, 1]^3
    unreachable: np.ndarray  # (16,) bool: IK residual above IK_FLAG_RESIDUAL_M
    valid: np.ndarray  # (16,) bool: executed (mask)
    gripper_closed: np.ndarray  # (16,) bool: gripper state after the waypoint
    gripper_stop: np.ndarray  # (16,) bool: the arm stopped there for the gripper to act
    gripper_closure: np.ndarray  # (16,) measured closure in [0, 1]
    sim_time_s: np.ndarray  # (16,) when the waypoint was reached (or its hold ended)
    q_rad: np.ndarray  # (16, 6) IK solutions
    start_time_s: float
    end_time_s: float
    motion_s: float  # sim seconds spent on planned motion (not holds)
    segment_motion_s: np.ndarray = field(default_factory=lambda: np.zeros(HORIZON))  # (16,)
    cut: int = HORIZON  # the next observation came after this many waypoints
    path_time_s: np.ndarray = field(default_factory=lambda: np.zeros(0))
    path_world_m: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    commanded_yaw_rad: np.ndarray = field(default_factory=lambda: np.zeros(HORIZON))  # (16,)
    """The wrist yaw each waypoint was solved for (unwrapped: it may leave [-pi/2, pi/2))."""


def validate_sequence(targets: np.ndarray, mask: np.ndarray | None = None) -> np.ndarray:
    """Check a sequence and its mask; return the mask as ``(16,)`` bool. Raises ValueError."""
    if not isinstance(targets, np.ndarray):
        raise ValueError(f"targets must be a numpy array, got {type(targets).__name__}")
    if targets.shape != (HORIZON, ACTION_DIM):
        raise ValueError(
            f"targets must have shape ({HORIZON}, {ACTION_DIM}) (x, y, z, yaw, gripper per "
            "waypoint), "
            f"got {targets.shape}"
        )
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
        wrist: bool = True,
    ):
        """``wrist``: the hand turns to each waypoint's yaw; False holds it at yaw 0 (the
        paper's fixed wrist) whatever the yaw column says."""
        self.robot = robot
        self.wrist = wrist
        self.config = config or ExecutorConfig()
        self.kin = kinematics or ArmKinematics()
        self.planner = TrajectoryPlanner(ARM_DOF, self.config.limits)
        self.timers = timers or Timers()
        self._q_prev: np.ndarray | None = None
        self._path_t: list[float] = []
        self._path_p: list[np.ndarray] = []
        self.closed = False
        """The gripper's commanded state (the robot starts open)."""
        self._moving: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None
        """Commanded joint position, velocity and acceleration where a cut sequence left the
        arm in motion (the next plan starts there); None when the arm is at rest."""

    def reset(self) -> None:
        """Forget the IK warm start and any motion in progress (call when the arm was
        teleported)."""
        self._q_prev = None
        self._moving = None

    def command_gripper(self, closed: bool) -> None:
        """Open or close at once, without holding (the cell lets go this way)."""
        self.robot.command_gripper(closed)
        self.closed = closed

    def _plan(self, waypoints: np.ndarray, stop: np.ndarray | None = None):
        """A path from the arm's state: the commanded motion a cut sequence left, else rest at
        the measured joints."""
        if self._moving is None:
            return self.planner.plan(self.robot.arm_q_rad(), waypoints, stop=stop)
        q, v, a = self._moving
        self._moving = None
        return self.planner.plan(q, waypoints, stop=stop, v_start=v, a_start=a)

    # -- low-level motion ---------------------------------------------------------------
    @property
    def _record_every(self) -> int:
        """Physics steps between two recorded hand positions (``record_hz``)."""
        return max(1, round(1.0 / (self.config.record_hz * self.robot.dt_s)))

    def _record(self) -> None:
        self._path_t.append(self.robot.sim_time_s)
        self._path_p.append(self.robot.tcp_position_world())

    def _hold(self, seconds: float) -> None:
        self._moving = None
        q = self.robot.arm_q_rad()
        zero = np.zeros_like(q)
        every = self._record_every
        for k in range(int(round(seconds / self.robot.dt_s))):
            self.robot.command_arm(q, zero)
            self.robot.step(1)
            if k % every == every - 1:
                self._record()

    def _follow(self, pos: np.ndarray, vel: np.ndarray) -> None:
        """Stream one joint command per physics step."""
        every = self._record_every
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
            path = self._plan(np.asarray(q_goal_rad)[None])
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
        ``(mask, commanded_world (16,3), clipped (16,), IKResult, wrist yaw (16,))``."""
        mask = validate_sequence(targets_norm, mask)
        hand = targets_norm[:, :HAND_DIM]
        yaw_norm = targets_norm[:, YAW_INDEX]
        clipped = np.any(np.abs(hand) > 1.0, axis=1)  # a yaw is never clipped: it wraps
        commanded = normalised_to_world(np.clip(hand, -1.0, 1.0))
        q_init = self._q_prev if self._q_prev is not None else self.robot.arm_q_rad()
        yaw_now = float(hand_yaw(self.kin.fk(q_init[None])[1][0]))
        if self.wrist:
            yaw = unwrap_yaw(normalised_to_yaw(yaw_norm), yaw_now)
        else:
            yaw = np.zeros(HORIZON)
        with self.timers("ik"):
            ik = self.kin.ik_topdown(commanded, yaw, q_init, yaw_init_rad=yaw_now)
        return mask, commanded, clipped, ik, yaw

    def execute(
        self,
        targets_norm: np.ndarray,
        mask: np.ndarray | None = None,
        on_waypoint: Callable[[int], None] | None = None,
        hold_masked: bool = True,
        cut: int = HORIZON,
    ) -> ExecutionRecord:
        """Execute one sequence (see module docstring). ``mask (16,)`` marks valid waypoints;
        the arm holds still ``hold_s_per_waypoint`` for each invalid one, unless ``hold_masked``
        is False (an interrupted sequence: the next one takes over at once). ``cut``: the next
        observation arrives after waypoint ``cut - 1``, so later waypoints do not run (the arm
        passes the last one at speed). ``on_waypoint(i)`` is called once waypoint ``i`` (and its
        gripper action) is done: the cell judges grasps there."""
        mask, commanded, clipped, ik, yaw = self.solve(targets_norm, mask)
        cfg = self.config
        start = self.robot.sim_time_s
        valid_idx = np.flatnonzero(mask)
        runs = valid_idx < cut
        closing, change = self._gripper_changes(targets_norm, valid_idx)
        with self.timers("ruckig"):
            path = self._plan(ik.q_rad[valid_idx], stop=change[valid_idx])
        reached = np.full((HORIZON, 3), np.nan)
        times_at = np.zeros(HORIZON)
        grip_state = np.zeros(HORIZON, dtype=bool)
        closure = np.zeros(HORIZON)
        segment_s = np.zeros(HORIZON)
        motion_s = 0.0
        seg = 0
        for i in range(HORIZON):
            if mask[i] and i < cut:
                with self.timers("ruckig"):
                    pos, vel = path.sample_segment(seg, self.robot.dt_s)
                self._follow(pos, vel)
                segment_s[i] = len(pos) * self.robot.dt_s
                motion_s += segment_s[i]
                seg += 1
                if change[i]:
                    self._act_gripper(bool(closing[i]))
            elif hold_masked and i < cut:
                self._hold(cfg.hold_s_per_waypoint)
            else:
                times_at[i] = self.robot.sim_time_s
                grip_state[i] = self.closed
                closure[i] = self.robot.gripper_closure()
                continue
            reached[i] = self.robot.tcp_position_world()
            times_at[i] = self.robot.sim_time_s
            grip_state[i] = self.closed
            closure[i] = self.robot.gripper_closure()
            if on_waypoint is not None:
                on_waypoint(i)
        ran = valid_idx[runs]
        if len(ran):
            self._q_prev = ik.q_rad[ran[-1]].copy()
            if len(ran) < len(valid_idx) and not change[ran[-1]]:  # cut in motion: keep going
                self._moving = path.state_after(len(ran) - 1)
        path_t, path_p = self.take_path()
        target = np.array(targets_norm, dtype=np.float64)
        if not self.wrist:
            target[:, YAW_INDEX] = 0.0
        return ExecutionRecord(
            target_norm=target,
            commanded_world_m=commanded,
            reached_world_m=reached,
            ik_residual_m=ik.pos_err_m,
            clipped=clipped,
            unreachable=ik.pos_err_m > IK_FLAG_RESIDUAL_M,
            valid=mask & (np.arange(HORIZON) < cut),
            gripper_closed=grip_state,
            gripper_stop=change & (np.arange(HORIZON) < cut),
            gripper_closure=closure,
            sim_time_s=times_at,
            q_rad=ik.q_rad,
            start_time_s=start,
            end_time_s=self.robot.sim_time_s,
            motion_s=motion_s,
            segment_motion_s=segment_s,
            path_time_s=path_t,
            path_world_m=path_p,
            cut=int(cut),
            commanded_yaw_rad=yaw,
        )

    def _gripper_changes(self, targets_norm: np.ndarray, valid_idx: np.ndarray):
        """``(16,)`` commanded closed, and where the command changes along the valid waypoints
        (from the gripper's state now)."""
        closing = gripper_closed(targets_norm[:, -1])
        before = np.r_[self.closed, closing[valid_idx][:-1]]
        change = np.zeros(HORIZON, dtype=bool)
        change[valid_idx] = closing[valid_idx] != before
        return closing, change

    def _act_gripper(self, closed: bool) -> None:
        """Close (settle, close, hold) or open (open, hold) with the arm still."""
        g = self.config.gripper
        if closed:
            self._hold(g.settle_before_close_s)
            self.command_gripper(True)
            self._hold(g.close_s)
        else:
            self.command_gripper(False)
            self._hold(g.open_s)
