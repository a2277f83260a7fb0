"""The one round loop: any :class:`Policy` in the grasping cell, watched by observers.

Evaluation (``grasp-mars-eval``), dataset generation (``grasp-mars-generate``, whose recorder is
an observer), Rerun replays (an observer) and the evaluation rounds during training all run
rounds through :func:`run_round`, so intervals, budgets, cut sequences and the time limit are
written once; :mod:`grasp_mars.rollout.runner` runs many of them on workers.

Round ``i`` of a run with seed ``S`` draws its scene, its policy randomness and its intervals
from ``np.random.SeedSequence([S, i, stream])`` (:mod:`grasp_mars.rollout.seeding`), so a round
does not depend on which rounds ran before it.

When observations arrive (:class:`IntervalConfig`, or the policy's own ``observe_every``):

* ``fixed`` at 16 (the paper's protocol): every observation is taken with the arm parked at the
  observe pose (a camera that needs the arm out of the way) and the whole sequence runs; a
  round has ``interactions`` interactions;
* every other interval is intermittent control: ``fixed`` with ``max`` < 16 observes after every
  ``max`` waypoints, ``random`` (a link that drops out) after ``U{1..max}`` waypoints; a policy
  with ``observe_every = k`` (dense observation, an extra camera) also observes whenever k
  waypoints pass without an observation (every k under the protocol). The observation arrives
  wherever the arm is (only the round's first at the observe pose), the new sequence replaces
  what was left of the previous one, the arm carries on from the motion it was in and the
  gripper keeps its state; a round executes at most ``interval.waypoints`` waypoints
  (``INTERMITTENT_BUDGET``). An object still held or falling when an interaction ends counts
  when it lands; at the round's end the gripper lets go and what lands in the box then counts
  too (in the round, on no frame).

A round also ends when the table is clear, or once its sim time reaches
``SECONDS_PER_OBJECT`` per object (the MARS authors' protocol).
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np

from grasp_mars.cell import GraspCell, InteractionResult, Observation
from grasp_mars.constants import HORIZON
from grasp_mars.io import check_interrupted
from grasp_mars.rollout.metrics import RoundResult, jerk_stats, shaking_time_s
from grasp_mars.rollout.seeding import EVAL_STREAM, round_rngs

SECONDS_PER_OBJECT = 30.0
"""Sim-time limit of a round per object in it (the MARS authors' protocol: 30 s per object)."""

INTERVAL_KINDS = ("fixed", "random")
_SPEC = re.compile(r"(fixed|random)(\d+)")

INTERMITTENT_BUDGET = 1.5
"""An intermittent round may execute this many times the fixed protocol's ``interactions x 16``
waypoints (144 by default). With the same 96, the phase-aware oracle has no waypoint left to
try an object again and clears 0.900 (U{1..16}) and 0.889 (fixed 8) of the pile against 0.922
under the protocol (15 rounds, seed 0); with 144 it reaches its ceiling, 0.985 under both
(seeds 0-2, docs/evaluation.md)."""


@dataclass
class IntervalConfig:
    """When the next observation reaches the policy."""

    kind: str = "fixed"
    """fixed (every `max` waypoints, arm parked to observe) | random (after U{1..max})."""
    max: int = HORIZON
    """Longest interval in waypoints, 1-16 (the sequence length is 16)."""
    waypoints: int | None = None
    """Waypoints an intermittent round may execute (None = 1.5 x interactions x 16, 144 by
    default); the paper's 30 s of sim time per object bounds it as well."""
    mix: list[str] | None = None
    """Intervals to draw from, one per round (kind and max as one word), for example
    [fixed16,random16,fixed8] records a mixed-interval dataset; replaces kind and max."""

    @property
    def name(self) -> str:
        """``kind`` and ``max`` as one word (``random16``), as in ``mix``."""
        return f"{self.kind}{self.max}"

    @classmethod
    def parse(cls, name: str, waypoints: int | None = None) -> IntervalConfig:
        """The interval named ``name`` (``fixed16``, ``random8``, as in ``mix``); ValueError for
        another word or a length outside 1..16."""
        m = _SPEC.fullmatch(str(name))
        if m is None or not 1 <= int(m.group(2)) <= HORIZON:
            raise ValueError(
                f"an interval is fixed<N> or random<N> with N in 1..{HORIZON}, got {name!r}"
            )
        return cls(kind=m.group(1), max=int(m.group(2)), waypoints=waypoints)

    def draw(self, rng: np.random.Generator) -> IntervalConfig:
        """This round's interval: itself, or one of ``mix`` drawn with ``rng``."""
        if not self.mix:
            return self
        return IntervalConfig.parse(self.mix[int(rng.integers(len(self.mix)))], self.waypoints)

    def validate(self) -> None:
        if self.kind not in INTERVAL_KINDS:
            raise ValueError(f"interval.kind must be one of {INTERVAL_KINDS}, got {self.kind!r}")
        if not 1 <= self.max <= HORIZON:
            raise ValueError(f"interval.max must be in 1..{HORIZON}, got {self.max}")
        if self.waypoints is not None and self.waypoints < 1:
            raise ValueError(f"interval.waypoints must be >= 1, got {self.waypoints}")
        for spec in self.mix or []:
            try:
                IntervalConfig.parse(spec)
            except ValueError:
                raise ValueError(
                    f"interval.mix entries are fixed<N> or random<N> with N in 1..{HORIZON}, "
                    f"got {spec!r}"
                ) from None


@runtime_checkable
class Policy(Protocol):
    """What the round loop needs of a policy (scripted or learned).

    Optional: ``observe_every: int | None`` (waypoints between observations of a
    dense-observation policy) and ``feedback(result: InteractionResult)`` (called after each
    interaction)."""

    name: str

    def reset(self, rng: np.random.Generator) -> None:
        """Start a round; ``rng`` is the round's own policy stream."""

    def select_sequence(self, obs: Observation) -> np.ndarray | tuple[np.ndarray, np.ndarray]:
        """``(16, 4)`` normalised actions (hand target, gripper command), optionally with a
        ``(16,)`` bool mask."""


class RoundObserver:
    """Hooks into one round (each a no-op here; override what you need)."""

    def on_sequence(self, obs: Observation, seq: np.ndarray, mask: np.ndarray) -> None:
        """The policy chose ``seq``; ``mask`` marks the waypoints that will run."""

    def on_waypoint(self, i: int, success: bool) -> None:
        """Waypoint ``i`` ran and was judged (``success``: a grasp succeeded so far)."""

    def on_interaction(
        self, obs: Observation, seq: np.ndarray, mask: np.ndarray, res: InteractionResult
    ) -> None:
        """The sequence ran; ``res`` is the cell's verdict."""

    def on_round_end(self, result: RoundResult) -> None:
        """The round is over."""


@dataclass
class _Tally:
    """A round's counts and motion sums, one interaction at a time."""

    attempts: int = 0
    successes: int = 0
    removed: int = 0
    lost: int = 0
    interactions: int = 0
    executed: int = 0
    motion_s: float = 0.0
    shaking_s: float = 0.0
    jerk_sum: float = 0.0
    jerk_n: int = 0

    def add(self, res: InteractionResult, waypoints: int) -> None:
        self.executed += waypoints
        self.interactions += 1
        self.attempts += res.attempted
        self.successes += res.success
        self.removed += len(res.removed)
        self.lost += len(res.lost)
        rec = res.record
        self.motion_s += rec.motion_s
        stops = tuple(int(i) for i in np.flatnonzero(rec.gripper_stop))
        self.shaking_s += shaking_time_s(
            rec.commanded_world_m, rec.valid, rec.segment_motion_s, stops
        )
        js, jn = jerk_stats(rec.path_time_s, rec.path_world_m)
        self.jerk_sum, self.jerk_n = self.jerk_sum + js, self.jerk_n + jn

    def result(self, seed: int, index: int, cell: GraspCell, interval: str) -> RoundResult:
        return RoundResult(
            seed=seed,
            index=index,
            objects=cell.objects_at_start,
            attempts=self.attempts,
            successes=self.successes,
            removed=self.removed,
            lost=self.lost,
            interactions=self.interactions,
            motion_s=self.motion_s,
            total_s=cell.round_time_s,
            shaking_s=self.shaking_s,
            jerk_sum=self.jerk_sum,
            jerk_samples=self.jerk_n,
            interval=interval,
        )


def fit_camera(policy: Policy, camera) -> None:
    """Tell a policy that reads the depth image which camera it comes from (its optional
    ``use_camera(camera)``): a learned policy refuses a camera other than its training data's
    (ValueError), a scripted rule adapts."""
    use = getattr(policy, "use_camera", None)
    if use is not None:
        use(camera)


class RoundStepper:
    """One round, one interaction at a time: what :func:`run_round` loops over, and what a
    step-wise caller (the gymnasium environment of :mod:`grasp_mars.envs`) drives itself.

    ``start`` resets the cell for round ``index`` of a run seeded ``seed`` and returns the round's
    policy generator; then, while ``running``, ``observe`` gives the next observation and
    ``execute(seq)`` runs the policy's sequence (cut by the interval, counted, judged);
    ``finish`` ends the round and returns its result. Observers see every step."""

    def __init__(
        self,
        cell: GraspCell,
        interval: IntervalConfig | None = None,
        observers: Sequence[RoundObserver] = (),
        stream: int | None = EVAL_STREAM,
    ):
        self.cell = cell
        self.base_interval = interval or IntervalConfig()
        self.base_interval.validate()
        self.observers = tuple(observers)
        self.stream = stream

    def start(self, seed: int, index: int, observe_every: int | None = None) -> np.random.Generator:
        """Reset the cell for round ``index`` of seed ``seed`` (``observe_every``: the policy's
        own camera, waypoints between its observations) and return the policy's generator."""
        scene_rng, policy_rng, self._interval_rng, mix_rng = round_rngs(
            seed, index, 4, stream=self.stream
        )
        self.seed, self.index = seed, index
        self.interval = self.base_interval.draw(mix_rng)
        self.every = observe_every
        cell = self.cell
        cell.reset(scene_rng)
        interval = self.interval
        self.intermittent = (
            observe_every is not None or interval.kind == "random" or interval.max < HORIZON
        )
        cell.parked = not self.intermittent  # else observations render the arm, self-filtered
        self.budget = interval.waypoints or int(
            INTERMITTENT_BUDGET * cell.config.interactions * HORIZON
        )
        self.time_limit_s = SECONDS_PER_OBJECT * cell.objects_at_start
        self.tally = _Tally()
        self._observe_s = 0.0
        return policy_rng

    @property
    def running(self) -> bool:
        """Whether the round goes on: time left, and objects and waypoints left (intermittent) or
        interactions left and the table not clear (the protocol)."""
        cell, tally = self.cell, self.tally
        if cell.round_time_s >= self.time_limit_s:
            return False
        if self.intermittent:
            return bool(cell.scene.objects) and tally.executed < self.budget
        return not cell.done

    def observe(self) -> Observation:
        """The next observation (at the observe pose under the protocol and for the round's
        first; wherever the arm is otherwise)."""
        obs, self._observe_s = self.cell.observe(
            move=not self.intermittent or self.tally.interactions == 0
        )
        return obs

    def cut(self) -> int:
        """Waypoints the next sequence may run before the next observation (draws a random
        interval)."""
        interval = self.interval
        j = HORIZON
        if interval.kind == "random":
            j = int(self._interval_rng.integers(1, interval.max + 1))
        elif self.intermittent:
            j = interval.max
        if self.every is not None:  # its own camera: k waypoints at most without an observation
            j = min(j, self.every)
        if self.intermittent:
            j = min(j, self.budget - self.tally.executed)
        return j

    def execute(
        self,
        obs: Observation,
        seq: np.ndarray,
        policy_mask: np.ndarray | None = None,
        name: str = "the policy",
    ) -> InteractionResult:
        """Run ``seq`` (``(16, 5)`` normalised, ``policy_mask`` its valid waypoints) decided on
        ``obs``, cut by the interval; ValueError when no waypoint is left to run."""
        j = self.cut()
        valid = np.ones(HORIZON, bool) if policy_mask is None else np.asarray(policy_mask, bool)
        mask = valid & (np.arange(HORIZON) < j)
        if not mask.any():
            raise ValueError(f"{name}'s mask selects no waypoint among the first {j}")
        for o in self.observers:
            o.on_sequence(obs, seq, mask)
        res = self.cell.execute(
            seq,
            valid,
            observe_s=self._observe_s,
            on_waypoint=self._on_waypoint if self.observers else None,
            interrupted=self.intermittent,
            cut=j,
        )
        self.last_mask = mask
        return res

    def record(self, obs: Observation, seq: np.ndarray, res: InteractionResult) -> None:
        """Count an executed interaction and show it to the observers (after the policy's
        feedback, as the recorder reads the policy's state of the interaction)."""
        for o in self.observers:
            o.on_interaction(obs, seq, self.last_mask, res)
        self.tally.add(res, int(self.last_mask.sum()))

    def _on_waypoint(self, i: int, success: bool) -> None:
        for o in self.observers:
            o.on_waypoint(i, success)

    def finish(self) -> RoundResult:
        """End the round: under intermittent control the gripper lets go of what it still holds
        and what lands in the box counts; the observers see the result."""
        tally = self.tally
        if self.intermittent:  # what is still held or falling: let go, and count where it lands
            removed, lost = self.cell.finish()
            tally.removed, tally.lost = tally.removed + len(removed), tally.lost + len(lost)
        result = tally.result(self.seed, self.index, self.cell, self.interval.name)
        for o in self.observers:
            o.on_round_end(result)
        return result


def run_round(
    cell: GraspCell,
    policy: Policy,
    seed: int,
    index: int,
    interval: IntervalConfig | None = None,
    observers: Sequence[RoundObserver] = (),
    stream: int | None = EVAL_STREAM,
) -> RoundResult:
    """Round ``index`` of a run seeded ``seed`` (``stream``: ``EVAL_STREAM`` for evaluation,
    None for datasets), timed and judged; ``observers`` see every step."""
    stepper = RoundStepper(cell, interval, observers, stream)
    policy.reset(stepper.start(seed, index, getattr(policy, "observe_every", None)))
    feedback = getattr(policy, "feedback", None)
    while stepper.running:
        check_interrupted()  # a Ctrl-C that a library swallowed still stops the round
        obs = stepper.observe()
        out = policy.select_sequence(obs)
        seq, policy_mask = out if isinstance(out, tuple) else (out, None)
        res = stepper.execute(obs, seq, policy_mask, policy.name)
        if feedback is not None:
            feedback(res)
        stepper.record(obs, seq, res)
    return stepper.finish()
