"""Jerk-limited joint trajectories through a chain of waypoints, with ruckig. No PyBullet.

Community ruckig has no intermediate waypoints, so a path through ``q_1..q_N`` is a chain of
segments. Each inner waypoint gets a *via velocity* so the arm passes through it without
stopping: ``v_i = (q_{i+1} - q_{i-1}) / (T_i + T_{i+1})`` per joint, where ``T_i`` is the
time-optimal rest-to-rest duration of segment ``i``; zero where that joint reverses direction
and at waypoints flagged as stops (grasp, release). Each segment starts from the exact end
state (position, velocity, acceleration) of the one before, so the whole chain is continuous
in position, velocity and acceleration and stays within the limits.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from ruckig import InputParameter, Result, Ruckig, RuckigError, Trajectory


@dataclass
class JointLimits:
    """Per-joint limits used for every trajectory (same value for all six arm joints)."""

    max_velocity_rad_s: float = 3.0
    """Below the xArm6's 3.14 rad/s joint speed limit."""
    max_acceleration_rad_s2: float = 10.0
    """Joint acceleration limit."""
    max_jerk_rad_s3: float = 100.0
    """Joint jerk limit (what makes the motion smooth)."""

    def validate(self) -> None:
        for name in ("max_velocity_rad_s", "max_acceleration_rad_s2", "max_jerk_rad_s3"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"executor.limits.{name} must be a positive number, got {value}")


@dataclass
class JointPath:
    """A chain of ruckig segments; ``segment_end_s[i]`` is when waypoint ``i`` is reached."""

    segments: list[Trajectory]
    segment_end_s: np.ndarray
    waypoints_rad: np.ndarray
    via_velocity_rad_s: np.ndarray

    @property
    def duration_s(self) -> float:
        return float(self.segment_end_s[-1]) if len(self.segment_end_s) else 0.0

    def at_time(self, t_s: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Joint position, velocity and acceleration at time ``t_s`` from the path's start."""
        i = int(np.searchsorted(self.segment_end_s, t_s, side="left"))
        i = min(i, len(self.segments) - 1)
        t0 = self.segment_end_s[i - 1] if i > 0 else 0.0
        pos, vel, acc = self.segments[i].at_time(float(np.clip(t_s - t0, 0.0, None)))
        return np.asarray(pos), np.asarray(vel), np.asarray(acc)

    def state_after(self, i: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Joint position, velocity and acceleration where segment ``i`` ends (waypoint ``i``)."""
        traj = self.segments[i]
        return tuple(np.asarray(x, dtype=np.float64) for x in traj.at_time(traj.duration))

    def sample_segment(self, i: int, dt_s: float) -> tuple[np.ndarray, np.ndarray]:
        """Joint position and velocity ``(n, dof)`` every ``dt_s`` through segment ``i`` alone,
        ending exactly at its waypoint (the executor streams one waypoint at a time)."""
        traj = self.segments[i]
        n = max(1, int(np.ceil(traj.duration / dt_s - 1e-9)))
        samples = [
            traj.at_time(float(t)) for t in np.minimum(np.arange(1, n + 1) * dt_s, traj.duration)
        ]
        return np.array([p for p, _, _ in samples]), np.array([v for _, v, _ in samples])

    def sample(self, dt_s: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Times ``(N,)`` and joint position/velocity/acceleration ``(N, dof)`` every ``dt_s``,
        ending exactly at the final waypoint."""
        n = max(1, int(np.ceil(self.duration_s / dt_s - 1e-9)))
        times = np.minimum(np.arange(1, n + 1) * dt_s, self.duration_s)
        out = [self.at_time(t) for t in times]
        pos, vel, acc = (np.array([o[k] for o in out]) for k in range(3))
        return times, pos, vel, acc


class _Still:
    """A zero-length segment: the arm is already at the waypoint, at rest (ruckig refuses a
    segment whose start and target states coincide, as when a policy repeats a target)."""

    def __init__(self, q: np.ndarray):
        self.q = [float(x) for x in q]
        self.duration = 0.0

    def at_time(self, t: float):
        zeros = [0.0] * len(self.q)
        return list(self.q), zeros, list(zeros)


class TrajectoryPlanner:
    """Plans :class:`JointPath` chains for a ``dof``-joint arm."""

    def __init__(self, dof: int, limits: JointLimits | None = None):
        self.dof = dof
        self.limits = limits or JointLimits()
        self._otg = Ruckig(dof)

    def _segment(self, q0, v0, a0, q1, v1) -> Trajectory | _Still | None:
        still = 1e-9
        if (
            np.all(np.abs(np.asarray(q1) - np.asarray(q0)) < still)
            and np.all(np.abs(v0) < still)
            and np.all(np.abs(v1) < still)
            and np.all(np.abs(a0) < still)
        ):
            return _Still(np.asarray(q1))
        inp = InputParameter(self.dof)
        inp.current_position = list(q0)
        inp.current_velocity = list(v0)
        inp.current_acceleration = list(a0)
        inp.target_position = list(q1)
        inp.target_velocity = list(v1)
        inp.target_acceleration = [0.0] * self.dof
        inp.max_velocity = [self.limits.max_velocity_rad_s] * self.dof
        inp.max_acceleration = [self.limits.max_acceleration_rad_s2] * self.dof
        inp.max_jerk = [self.limits.max_jerk_rad_s3] * self.dof
        traj = Trajectory(self.dof)
        try:
            result = self._otg.calculate(inp, traj)
        except RuckigError:  # ruckig raises on degenerate inputs instead of returning an error
            return None
        if result not in (Result.Working, Result.Finished):
            return None
        return traj

    def rest_to_rest_durations(self, q_start: np.ndarray, waypoints: np.ndarray) -> np.ndarray:
        """Time-optimal duration of each segment if the arm stopped at every waypoint."""
        zeros = np.zeros(self.dof)
        prev = np.asarray(q_start, dtype=np.float64)
        out = []
        for q in waypoints:
            traj = self._segment(prev, zeros, zeros, q, zeros)
            out.append(traj.duration if traj is not None else 0.0)
            prev = q
        return np.asarray(out)

    def via_velocities(
        self, q_start: np.ndarray, waypoints: np.ndarray, stop: np.ndarray
    ) -> np.ndarray:
        """Via velocity ``(N, dof)`` at each waypoint (see module docstring)."""
        q = np.vstack([q_start[None], waypoints])  # (N+1, dof): q[0] is the start
        durations = self.rest_to_rest_durations(q_start, waypoints)
        n = len(waypoints)
        v = np.zeros((n, self.dof))
        vmax = 0.95 * self.limits.max_velocity_rad_s
        for i in range(n - 1):  # waypoint i is q[i+1]; the last waypoint always stops
            if stop[i]:
                continue
            d_in, d_out = q[i + 1] - q[i], q[i + 2] - q[i + 1]
            span = durations[i] + durations[i + 1]
            if span <= 0:
                continue
            vi = (q[i + 2] - q[i]) / span
            vi[np.sign(d_in) * np.sign(d_out) <= 0] = 0.0  # reversal or no motion: stop joint
            v[i] = np.clip(vi, -vmax, vmax)
        return v

    def plan(
        self,
        q_start: np.ndarray,
        waypoints: np.ndarray,
        stop: np.ndarray | None = None,
        v_start: np.ndarray | None = None,
        a_start: np.ndarray | None = None,
    ) -> JointPath:
        """Chain of segments from ``q_start`` through ``waypoints (N, dof)``.

        ``stop (N,)`` marks waypoints where the arm must come to rest (the last always does).
        """
        waypoints = np.asarray(waypoints, dtype=np.float64)
        n = len(waypoints)
        stop = np.zeros(n, dtype=bool) if stop is None else np.asarray(stop, dtype=bool)
        v_via = self.via_velocities(np.asarray(q_start, dtype=np.float64), waypoints, stop)
        pos = np.asarray(q_start, dtype=np.float64)
        vel = np.zeros(self.dof) if v_start is None else np.asarray(v_start, dtype=np.float64)
        acc = np.zeros(self.dof) if a_start is None else np.asarray(a_start, dtype=np.float64)
        segments, ends, t = [], [], 0.0
        for i in range(n):
            traj = self._segment(pos, vel, acc, waypoints[i], v_via[i])
            if traj is None:  # via velocity not reachable from this state: stop there instead
                v_via[i] = 0.0
                traj = self._segment(pos, vel, acc, waypoints[i], v_via[i])
            if traj is None:
                raise RuntimeError(f"ruckig could not plan segment {i}")
            segments.append(traj)
            t += traj.duration
            ends.append(t)
            pos, vel, acc = (np.asarray(x) for x in traj.at_time(traj.duration))
        return JointPath(segments, np.asarray(ends), waypoints, v_via)
