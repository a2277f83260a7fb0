"""Grasp metrics as pure functions over recorded rounds (no simulator, no torch).

* GSR = successful grasps / grasp attempts (over all rounds).
* DR  = mean over rounds of (objects removed into the box / objects in the round).
* MSR = grasp time / total time per round, averaged over rounds: grasp time is the sim time the
  hand spends executing planned motion of a sequence; total time is the whole round's sim time
  from the end of scene setup, observe-pose moves, gripper holds and masked-waypoint holds
  included. Pauses lower it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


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

    def to_dict(self) -> dict:
        d = dict(self.__dict__)
        d["gsr"] = self.successes / self.attempts if self.attempts else 0.0
        d["dr"] = self.removed / self.objects if self.objects else 0.0
        d["msr"] = self.motion_s / self.total_s if self.total_s > 0 else 0.0
        return d


def grasp_success_rate(rounds: list[RoundResult]) -> float:
    attempts = sum(r.attempts for r in rounds)
    return sum(r.successes for r in rounds) / attempts if attempts else 0.0


def declutter_rate(rounds: list[RoundResult]) -> float:
    rates = [r.removed / r.objects for r in rounds if r.objects > 0]
    return float(np.mean(rates)) if rates else 0.0


def motion_smooth_ratio(rounds: list[RoundResult]) -> float:
    ratios = [r.motion_s / r.total_s for r in rounds if r.total_s > 0]
    return float(np.mean(ratios)) if ratios else 0.0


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
    }
