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
from grasp_mars.evaluation.metrics import RoundResult, jerk_stats, shaking_time_s

EVAL_STREAM = 1
"""Evaluation rounds draw from ``SeedSequence([seed, index, EVAL_STREAM])``, dataset rounds from
``SeedSequence([seed, index])``: different entropy, so no evaluation scene repeats a generated
one whatever seeds the two use."""

SECONDS_PER_OBJECT = 30.0
"""Sim-time limit of a round per object in it (the MARS authors' protocol: 30 s per object)."""


def round_rngs(
    seed: int, index: int, n: int = 2, stream: int | None = None
) -> list[np.random.Generator]:
    """Independent generators for round ``index`` of a run seeded ``seed``: scene, policy and
    (for datasets) interval. Child k of the round's ``SeedSequence`` does not depend on ``n``,
    so asking for more streams leaves the first ones unchanged. ``stream`` separates
    evaluation from generation (``EVAL_STREAM``)."""
    entropy = [seed, index] if stream is None else [seed, index, stream]
    return [np.random.default_rng(ss) for ss in np.random.SeedSequence(entropy).spawn(n)]


def run_round(
    cell: GraspCell,
    policy,
    seed: int,
    index: int,
    random_interval_max: int | None = None,
    observer=None,
) -> RoundResult:
    """One round at the fixed interval: every observation at the observe pose, 16 waypoints
    each, ``interactions`` of them.

    Intermittent variants, for the same ``interactions * 16`` waypoints in all, the round's
    first observation at the observe pose and the later ones wherever the arm is, each cutting
    what was left of the previous sequence: a policy with ``observe_every = k`` (dense
    observation) is observed every k waypoints; with ``random_interval_max = m`` the next
    observation comes after ``U{1..m}`` waypoints (the round's own interval stream).

    A round also ends once its sim time reaches ``SECONDS_PER_OBJECT`` per object.
    ``observer(obs, seq, mask, result)``, if given, sees every interaction (replays)."""
    scene_rng, policy_rng, interval_rng = round_rngs(seed, index, 3, stream=EVAL_STREAM)
    cell.reset(scene_rng)
    policy.reset(policy_rng)
    attempts = successes = removed = lost = interactions = 0
    motion_s = shaking_s = jerk_sum = 0.0
    jerk_n = 0
    stops = (cell.config.executor.gripper.close_after, cell.config.executor.gripper.open_after)
    every = getattr(policy, "observe_every", None)
    intermittent = every is not None or random_interval_max is not None
    budget = cell.config.interactions * HORIZON
    executed = 0

    time_limit_s = SECONDS_PER_OBJECT * cell.objects_at_start

    def more() -> bool:
        if cell.round_time_s >= time_limit_s:
            return False
        if not intermittent:
            return not cell.done
        return bool(cell.scene.objects) and executed < budget

    while more():
        obs, observe_s = cell.observe(move=not intermittent or interactions == 0)
        out = policy.select_sequence(obs)
        seq, mask = out if isinstance(out, tuple) else (out, None)
        if not intermittent:
            res = cell.execute(seq, mask, observe_s=observe_s)
        else:
            j = (
                every
                if every is not None
                else int(interval_rng.integers(1, random_interval_max + 1))
            )
            j = min(j, budget - executed)
            cut = np.arange(HORIZON) < j
            mask = cut if mask is None else (cut & mask)
            executed += j
            res = cell.execute(seq, mask, observe_s=observe_s, interrupted=j < HORIZON)
        if hasattr(policy, "feedback"):
            policy.feedback(res)
        if observer is not None:
            observer(obs, seq, mask, res)
        interactions += 1
        attempts += res.attempted
        successes += res.success
        removed += len(res.removed)
        lost += len(res.lost)
        rec = res.record
        motion_s += rec.motion_s
        shaking_s += shaking_time_s(rec.commanded_world_m, rec.valid, rec.segment_motion_s, stops)
        js, jn = jerk_stats(rec.path_time_s, rec.path_world_m)
        jerk_sum, jerk_n = jerk_sum + js, jerk_n + jn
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
        shaking_s=shaking_s,
        jerk_sum=jerk_sum,
        jerk_samples=jerk_n,
    )


def run_rounds(
    cell: GraspCell,
    policy,
    rounds: int,
    seed: int,
    random_interval_max: int | None = None,
    observer_for=None,
) -> Iterator[tuple[RoundResult, float]]:
    """Yield ``(result, wall_s)`` for rounds ``0..rounds-1``; ``observer_for(i)`` gives round
    i's observer (or None)."""
    for i in range(rounds):
        t0 = time.perf_counter()
        observer = observer_for(i) if observer_for is not None else None
        result = run_round(cell, policy, seed, i, random_interval_max, observer)
        yield result, time.perf_counter() - t0
