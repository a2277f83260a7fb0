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
from grasp_mars.evaluation.metrics import RoundResult


def round_rngs(seed: int, index: int, n: int = 2) -> list[np.random.Generator]:
    """Independent generators for round ``index`` of a run seeded ``seed``: scene, policy and
    (for datasets) interval. Child k of ``SeedSequence([seed, index])`` does not depend on
    ``n``, so asking for more streams leaves the first ones unchanged."""
    return [np.random.default_rng(ss) for ss in np.random.SeedSequence([seed, index]).spawn(n)]


def run_round(cell: GraspCell, policy, seed: int, index: int) -> RoundResult:
    scene_rng, policy_rng = round_rngs(seed, index)
    cell.reset(scene_rng)
    policy.reset(policy_rng)
    attempts = successes = removed = lost = interactions = 0
    motion_s = 0.0
    while not cell.done:
        obs, observe_s = cell.observe()
        out = policy.select_sequence(obs)
        seq, mask = out if isinstance(out, tuple) else (out, None)
        res = cell.execute(seq, mask, observe_s=observe_s)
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
