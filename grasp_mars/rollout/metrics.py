"""Grasp metrics as pure functions over recorded rounds (no simulator, no torch).

* GSR = successful grasps / grasp attempts (over all rounds).
* DR  = mean over rounds of (objects removed into the box / objects in the round).
* MSR = grasp time / total time per round, averaged over rounds: grasp time is the sim time the
  hand spends executing planned motion of a sequence, minus the motion that only undoes the
  previous one (shaking, :func:`shaking_time_s`); total time is the whole round's sim time
  from the end of scene setup, observe-pose moves, gripper holds and masked-waypoint holds
  included. Pauses and shaking lower it.
* Mean hand jerk: mean norm of the third time derivative of the recorded hand path (m/s^3,
  finite differences of the 30 Hz path within each sequence).
* Time per object: a round's sim time over the objects it removed (all rounds pooled).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from grasp_mars.constants import GRIPPER_CLOSE_AFTER, GRIPPER_OPEN_AFTER

METRICS_VERSION = 3
"""Bumped whenever a metric's definition changes (2: the MSR shaking rule of 2026-12-16; 3: a
grasp judged after every waypoint until the gripper opens, 2026-12-17), so a
cached evaluation made under an older definition is not reused (it is part of the pipeline's
evaluation-stage key)."""


@dataclass
class RoundResult:
    """One round, as the round runner records it."""

    seed: int
    index: int
    objects: int
    attempts: int
    successes: int
    removed: int
    lost: int
    interactions: int
    motion_s: float
    total_s: float
    shaking_s: float = 0.0
    jerk_sum: float = 0.0
    jerk_samples: int = 0
    interval: str = "fixed16"
    """The round's interval (``IntervalConfig.name``: a mixed run draws one per round)."""

    @property
    def grasp_s(self) -> float:
        return max(0.0, self.motion_s - self.shaking_s)

    @property
    def msr(self) -> float:
        return self.grasp_s / self.total_s if self.total_s > 0 else 0.0

    def to_dict(self) -> dict:
        d = dict(self.__dict__)
        d["gsr"] = self.successes / self.attempts if self.attempts else 0.0
        d["dr"] = self.removed / self.objects if self.objects else 0.0
        d["grasp_s"] = self.grasp_s
        d["msr"] = self.msr
        d["mean_jerk_m_s3"] = self.jerk_sum / self.jerk_samples if self.jerk_samples else 0.0
        return d


def shaking_time_s(
    commanded_m: np.ndarray,
    valid: np.ndarray,
    segment_s: np.ndarray,
    stops: tuple[int, ...] = (GRIPPER_CLOSE_AFTER, GRIPPER_OPEN_AFTER),
    min_step_m: float = 0.005,
) -> float:
    """Motion time of segments that reverse the previous one (back and forth).

    Over the executed waypoints in order, the segment into waypoint ``k`` reverses when it
    moves back along the previous segment by at least ``min_step_m`` (its displacement's
    component against the previous one's direction), both move at least ``min_step_m``, and the
    waypoint between them is not a gripper stop (the arm stops there by design: down to grasp,
    then up). Its motion time counts as shaking. A turn of about 90 degrees (up, then towards
    the box) is not a reversal: with a sign test alone, 2 mm of waypoint noise at such a corner
    would count it as shaking half the time."""
    idx = np.flatnonzero(valid)
    total = 0.0
    for a, b, c in zip(idx[:-2], idx[1:-1], idx[2:], strict=False):
        d1, d2 = commanded_m[b] - commanded_m[a], commanded_m[c] - commanded_m[b]
        n1 = float(np.linalg.norm(d1))
        if b in stops or n1 < min_step_m or np.linalg.norm(d2) < min_step_m:
            continue
        if -float(d1 @ d2) / n1 >= min_step_m:
            total += float(segment_s[c])
    return total


def jerk_stats(times_s: np.ndarray, path_m: np.ndarray) -> tuple[float, int]:
    """(sum of jerk norms, samples) of one recorded path by third finite differences."""
    if len(times_s) < 4:
        return 0.0, 0
    dt = np.diff(times_s)
    if np.any(dt <= 0):
        return 0.0, 0
    v = np.diff(path_m, axis=0) / dt[:, None]
    a = np.diff(v, axis=0) / dt[1:, None]
    j = np.diff(a, axis=0) / dt[2:, None]
    return float(np.linalg.norm(j, axis=1).sum()), int(len(j))


def grasp_success_rate(rounds: list[RoundResult]) -> float:
    attempts = sum(r.attempts for r in rounds)
    return sum(r.successes for r in rounds) / attempts if attempts else 0.0


def declutter_rate(rounds: list[RoundResult]) -> float:
    rates = [r.removed / r.objects for r in rounds if r.objects > 0]
    return float(np.mean(rates)) if rates else 0.0


def motion_smooth_ratio(rounds: list[RoundResult]) -> float:
    ratios = [r.msr for r in rounds if r.total_s > 0]
    return float(np.mean(ratios)) if ratios else 0.0


def spread(values: list[float]) -> dict:
    v = np.asarray(values, dtype=float)
    return (
        {
            "mean": float(v.mean()),
            "std": float(v.std()),
            "min": float(v.min()),
            "max": float(v.max()),
        }
        if len(v)
        else {}
    )


def aggregate(rounds: list[RoundResult]) -> dict:
    return {
        "gsr": grasp_success_rate(rounds),
        "dr": declutter_rate(rounds),
        "msr": motion_smooth_ratio(rounds),
        "attempts": int(sum(r.attempts for r in rounds)),
        "successes": int(sum(r.successes for r in rounds)),
        "removed": int(sum(r.removed for r in rounds)),
        "objects": int(sum(r.objects for r in rounds)),
        "lost": int(sum(r.lost for r in rounds)),
        "rounds": len(rounds),
        "mean_jerk_m_s3": (
            sum(r.jerk_sum for r in rounds) / max(1, sum(r.jerk_samples for r in rounds))
        ),
        "time_per_object_s": (
            sum(r.total_s for r in rounds) / sum(r.removed for r in rounds)
            if sum(r.removed for r in rounds)
            else None
        ),
        "per_round_spread": {
            "gsr": spread([r.successes / r.attempts if r.attempts else 0.0 for r in rounds]),
            "dr": spread([r.removed / r.objects if r.objects else 0.0 for r in rounds]),
            "msr": spread([r.msr for r in rounds]),
        },
    }
