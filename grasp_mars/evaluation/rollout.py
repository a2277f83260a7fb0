"""The round runner: any policy through one small interface, rounds of the grasping cell.

A policy is any object with ``reset(rng)`` and ``select_sequence(obs) -> (16, 3)`` (optionally
a ``(sequence, mask)`` tuple). Round ``i`` of a run with seed ``S`` draws its scene and its
policy randomness from ``np.random.SeedSequence([S, i])``, so a round does not depend on which
rounds ran before it.
"""

from __future__ import annotations

import time
from collections.abc import Iterator

import numpy as np

from grasp_mars.cell import GraspCell
from grasp_mars.constants import HORIZON
from grasp_mars.evaluation.metrics import RoundResult


def round_rngs(seed: int, index: int, n: int = 2) -> list[np.random.Generator]:
    """Independent generators for round ``index`` of a run seeded ``seed``: scene, policy and
    (for datasets) interval. Child k of ``SeedSequence([seed, index])`` does not depend on
    ``n``, so asking for more streams leaves the first ones unchanged."""
    return [np.random.default_rng(ss) for ss in np.random.SeedSequence([seed, index]).spawn(n)]


def run_round(cell: GraspCell, policy, seed: int, index: int) -> RoundResult:
    """One round. A policy with ``observe_every = k`` (dense observation) is observed every k
    waypoints instead: the round's first observation at the observe pose, the later ones
    wherever the arm is, each cutting what was left of the previous sequence, for the same
    ``interactions * 16`` waypoints in all."""
    scene_rng, policy_rng = round_rngs(seed, index)
    cell.reset(scene_rng)
    policy.reset(policy_rng)
    attempts = successes = removed = lost = interactions = 0
    motion_s = 0.0
    every = getattr(policy, "observe_every", None)
    budget = cell.config.interactions * HORIZON
    executed = 0

    def more() -> bool:
        if every is None:
            return not cell.done
        return bool(cell.scene.objects) and executed < budget

    while more():
        obs, observe_s = cell.observe(move=every is None or interactions == 0)
        out = policy.select_sequence(obs)
        seq, mask = out if isinstance(out, tuple) else (out, None)
        if every is None:
            res = cell.execute(seq, mask, observe_s=observe_s)
        else:
            j = min(every, budget - executed)
            cut = np.arange(HORIZON) < j
            mask = cut if mask is None else (cut & mask)
            executed += j
            res = cell.execute(seq, mask, observe_s=observe_s, interrupted=j < HORIZON)
        if hasattr(policy, "feedback"):
            policy.feedback(res)
        interactions += 1
        attempts += res.attempted
        successes += res.success
        removed += len(res.removed)
        lost += len(res.lost)
        motion_s += res.record.motion_s
    return RoundResult(
        seed=seed,
        index=index,
        objects=cell.objects_at_start,
        attempts=attempts,
        successes=successes,
        removed=removed,
        lost=lost,
        interactions=interactions,
        motion_s=motion_s,
        total_s=cell.round_time_s,
    )


def run_rounds(
    cell: GraspCell, policy, rounds: int, seed: int
) -> Iterator[tuple[RoundResult, float]]:
    """Yield ``(result, wall_s)`` for rounds ``0..rounds-1``."""
    for i in range(rounds):
        t0 = time.perf_counter()
        result = run_round(cell, policy, seed, i)
        yield result, time.perf_counter() - t0
