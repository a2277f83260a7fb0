"""Scripted reference policies with the 4-phase structure of a grasp sequence.

Both build 16 hand targets from a pick point and a yaw: approach (0-3) from the hand's position
to above the pick point, descend (4-7) to it (the gripper command closes at 7), lift and carry
(8-11) towards the box, place (12-15) at the release point (the command opens at 15). Every
waypoint of a plan has its grasp's yaw (the wrist turns during the approach), so no plan's yaw
crosses the half turn's wrap.

* :class:`OraclePolicy` reads the true object vertices (privileged) and picks the most
  graspable object: the highest one whose grasp slab fits the open gripper between the jaws
  and whose closing sweep is clear of other objects, over the yaws a wrist can take (the
  object's principal axis and every 15 degrees; yaw 0 alone for a fixed wrist); the pick
  point is the centre of that slab's vertices.
* :class:`RandomPolicy` draws the pick point uniformly over the workspace floor region, or
  (``pick="depth"``) among depth pixels above the table, back-projected with the camera
  (optionally jittered in xy), or (``pick="mix"``) one of the two per plan; its yaw uniformly,
  or for depth picks the local axis of the depth points plus noise (``RandomConfig``).

Both are phase-aware (:class:`PlanFollower`): a plan is the 16-waypoint grasp sequence, and
when the next observation cuts it (intermittent control), the next sequence is what is left of
it, so the arm carries on from where it is: still approaching, it goes on to the pick point;
holding, it carries to the box and opens. When what is left is shorter than a sequence, the next
plan (from where this one ends) fills it, so a short interval wastes no waypoint; a plan made
while the gripper is closed is the carry alone. Under the fixed protocol every plan runs whole,
as one sequence, exactly as before the gripper command was part of the action.

No PyBullet here: policies see only an :class:`~grasp_mars.cell.Observation`-like object.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass

import numpy as np

from grasp_mars.constants import (
    GRIPPER_MAX_OPENING_M,
    GRIPPER_OPEN,
    HORIZON,
    RELEASE_POINT_WORLD_M,
    TABLE_TOP_Z_M,
    WORKSPACE_ORIGIN_WORLD_M,
    WORKSPACE_SIZE_M,
    YAW_INDEX,
)
from grasp_mars.control.action_space import (
    canonical_yaw,
    gripper_acts_ahead,
    normalised_to_world,
    schedule_commands,
    with_schedule,
    world_to_normalised,
    yaw_to_normalised,
)
from grasp_mars.geometry import depth_to_points_world, in_workspace
from grasp_mars.rollout.plan_queue import PlanQueue

MIN_TCP_Z_M = TABLE_TOP_Z_M + 0.007
"""Lowest TCP height: closing fingertips reach ~5 mm below the TCP."""
GRASP_DEPTH_M = 0.05
"""How far below an object's top the TCP closes."""
CARRY_Z_M = 0.22
PRE_GRASP_CLEARANCE_M = 0.10


def grasp_sequence_world(
    start_world_m: np.ndarray,
    pick_world_m: np.ndarray,
    release_world_m: np.ndarray | None = None,
    carry_z_m: float = CARRY_Z_M,
) -> np.ndarray:
    """The 4-phase sequence ``(16, 3)`` in world metres for one pick point (release over the
    box at ``RELEASE_POINT_WORLD_M`` unless given); for pick points ``(..., 3)`` (and starts
    ``(..., 3)`` or one), their sequences ``(..., 16, 3)``."""
    if release_world_m is None:
        release_world_m = np.asarray(RELEASE_POINT_WORLD_M)
    pick = np.asarray(pick_world_m, dtype=np.float64)
    start = np.broadcast_to(np.asarray(start_world_m, dtype=np.float64), pick.shape)
    release = np.asarray(release_world_m, dtype=np.float64)
    pre = pick.copy()
    pre[..., 2] = np.maximum(pick[..., 2] + PRE_GRASP_CLEARANCE_M, 0.12)
    lifted = pick.copy()
    lifted[..., 2] = carry_z_m
    w = np.empty(pick.shape[:-1] + (HORIZON, 3))
    # approach: rise to carry height while moving over the pick point, end above it
    for k, s in enumerate((0.25, 0.5, 0.75, 1.0)):
        w[..., k, :2] = (1 - s) * start[..., :2] + s * pre[..., :2]
        w[..., k, 2] = np.maximum(carry_z_m, pre[..., 2]) if k < 3 else pre[..., 2]
    # descend: straight down to the pick point
    for k, s in enumerate((0.4, 0.7, 0.9, 1.0)):
        w[..., 4 + k, :] = (1 - s) * pre + s * pick
    # lift and carry: straight up, then towards the box
    w[..., 8, :] = pick + np.array([0, 0, 0.05])
    w[..., 9, :] = lifted
    over_box = np.r_[release[:2], carry_z_m]
    w[..., 10, :] = lifted + 0.35 * (over_box - lifted)
    w[..., 11, :] = lifted + 0.7 * (over_box - lifted)
    # place: over the box, then down to the release height
    w[..., 12, :] = over_box
    w[..., 13, :] = np.r_[release[:2], (2 * carry_z_m + release[2]) / 3]
    w[..., 14, :] = np.r_[release[:2], (carry_z_m + 2 * release[2]) / 3]
    w[..., 15, :] = release
    return w


def grasp_plan(start_world_m: np.ndarray, pick_world_m: np.ndarray, yaw_rad) -> np.ndarray:
    """The ``(16, 5)`` normalised actions of the grasp sequence for one pick point, every
    waypoint at the grasp's yaw, with the 4-phase gripper commands: the oracle's plan, and the
    learned policies' proposals at their value maps' best grasps (``(..., 16, 5)`` for pick
    points ``(..., 3)`` and yaws ``(...)``)."""
    w = grasp_sequence_world(start_world_m, pick_world_m)
    hand = world_to_normalised(w).astype(np.float32)
    yaw = np.broadcast_to(yaw_to_normalised(yaw_rad).astype(np.float32)[..., None], w.shape[:-1])
    cmd = np.broadcast_to(schedule_commands().astype(np.float32), w.shape[:-1])
    return np.concatenate([hand, yaw[..., None], cmd[..., None]], -1)


@dataclass
class GraspCandidate:
    name: str
    pick_world_m: np.ndarray
    top_z_m: float
    width_m: float
    """The slab's extent between the jaws (across the closing direction)."""
    obstruction: int
    """Points of other objects in the fingers' closing sweep (0: clear)."""
    yaw_rad: float = 0.0
    """The jaw yaw (canonical): the fingers close along world y turned by it."""

    @property
    def clear(self) -> bool:
        return self.obstruction == 0


FINGER_HALF_WIDTH_X_M = 0.019
"""Half the finger pads' extent along the hand's x (the fingers close along its y)."""
PICK_X_OFFSETS_M = (-0.02, -0.01, 0.0, 0.01, 0.02)
YAW_BINS = 12
"""Yaws a turning wrist tries per object besides the principal axis: every 15 degrees of the
half turn."""


def hand_frame(points_world_m: np.ndarray, yaw_rad: float) -> np.ndarray:
    """``(N, 3)`` world points -> the hand frame at ``yaw_rad`` (x along the pads, y the closing
    direction, z up; both frames share the origin)."""
    c, s = np.cos(yaw_rad), np.sin(yaw_rad)
    p = np.asarray(points_world_m, dtype=np.float64)
    return np.stack([c * p[:, 0] + s * p[:, 1], -s * p[:, 0] + c * p[:, 1], p[:, 2]], axis=1)


def world_from_hand(point_hand: np.ndarray, yaw_rad: float) -> np.ndarray:
    """Inverse of :func:`hand_frame` for one point ``(3,)``."""
    c, s = np.cos(yaw_rad), np.sin(yaw_rad)
    u, w, z = point_hand
    return np.array([c * u - s * w, s * u + c * w, z])


def principal_yaw(xy: np.ndarray) -> float:
    """The jaw yaw that closes across the points' narrowest second-moment axis (``xy (N, 2)``):
    the fingers close along the eigenvector of the least spread."""
    d = np.asarray(xy, dtype=np.float64) - np.mean(xy, axis=0)
    _, vecs = np.linalg.eigh(d.T @ d / max(len(d), 1))
    minor = vecs[:, 0]  # closing direction (-sin yaw, cos yaw)
    return float(canonical_yaw(np.arctan2(-minor[0], minor[1])))


def candidate_yaws(xy: np.ndarray, wrist: bool) -> np.ndarray:
    """The yaws to try for an object whose top-slab points are ``xy (N, 2)``: 0 alone for a
    fixed wrist; else its principal axis (:func:`principal_yaw`) first, then ``YAW_BINS`` over
    the half turn."""
    if not wrist:
        return np.zeros(1)
    return np.r_[principal_yaw(xy), -np.pi / 2 + np.arange(YAW_BINS) * np.pi / YAW_BINS]


def sweep_obstruction(pick: np.ndarray, half_width_y_m: float, others: list[np.ndarray]) -> int:
    """How many surface points of other objects lie where the open fingers come down and close:
    within the pads' x band, between the object's side and the open finger, above the tips
    (all in the hand frame: x along the pads, y the closing direction). 0 means the sweep is
    clear."""
    count = 0
    for w in others:
        dy = np.abs(w[:, 1] - pick[1])
        inside = (
            (np.abs(w[:, 0] - pick[0]) < FINGER_HALF_WIDTH_X_M + 0.004)
            & (dy < GRIPPER_MAX_OPENING_M / 2 + 0.012)
            & (dy > half_width_y_m - 0.002)
            & (w[:, 2] > pick[2] - 0.006)
        )
        count += int(inside.sum())
    return count


def _grasp_at_yaw(slab: np.ndarray, others: list[np.ndarray], pick_z: float):
    """The best pick (hand frame) over the pads' offsets along x of a slab in the hand frame:
    ``(pick, width, obstruction, offset)``, the clear one with the narrowest slab under the
    pads, or the whole slab's centre when no offset has points under the pads."""
    x_mid = (slab[:, 0].min() + slab[:, 0].max()) / 2
    best = None
    for dx in PICK_X_OFFSETS_M:
        band = slab[np.abs(slab[:, 0] - (x_mid + dx)) < FINGER_HALF_WIDTH_X_M]
        if len(band) < 3 or (dx != 0 and not (band[:, 0].min() < x_mid + dx < band[:, 0].max())):
            continue
        width = float(band[:, 1].max() - band[:, 1].min())
        pick = np.array([x_mid + dx, (band[:, 1].max() + band[:, 1].min()) / 2, pick_z])
        cand = (pick, width, sweep_obstruction(pick, width / 2, others), abs(dx))
        if best is None or _rank(cand) > _rank(best):
            best = cand
    if best is None:
        width = float(slab[:, 1].max() - slab[:, 1].min())
        pick = np.array([x_mid, (slab[:, 1].max() + slab[:, 1].min()) / 2, pick_z])
        best = (pick, width, sweep_obstruction(pick, width / 2, others), 0.0)
    return best


def _rank(cand) -> tuple:
    """Clear first, then the narrowest slab, off-centre picks a little worse."""
    _, width, obstruction, offset = cand
    return (-obstruction, -width - 0.5 * offset)


def grasp_candidates(objects, wrist: bool = True) -> list[GraspCandidate]:
    """For each object (``.name``, ``.vertices_world_m``), its best top-down grasp: over the
    yaws a wrist may take (:func:`candidate_yaws`; yaw 0 alone for a fixed wrist) and pick
    points shifted along the pads over the object, the clear one with the narrowest slab
    between the jaws."""
    out = []
    verts = [obj.vertices_world_m for obj in objects]
    for i, obj in enumerate(objects):
        v = verts[i]
        others = verts[:i] + verts[i + 1 :]
        top = float(v[:, 2].max())
        pick_z = max(top - GRASP_DEPTH_M, MIN_TCP_Z_M, float(v[:, 2].min()) + 0.008)
        slab = v[v[:, 2] > pick_z - 0.006]
        best, best_yaw = None, 0.0
        for yaw in candidate_yaws(slab[:, :2], wrist):
            cand = _grasp_at_yaw(
                hand_frame(slab, yaw), [hand_frame(o, yaw) for o in others], pick_z
            )
            if best is None or _rank(cand) > _rank(best):
                best, best_yaw = cand, float(yaw)
        pick, width, obstruction, _ = best
        out.append(
            GraspCandidate(
                obj.name, world_from_hand(pick, best_yaw), top, width, obstruction, best_yaw
            )
        )
    return out


CARRY_FROM = 8
"""A plan made while the gripper is closed starts at the carry (waypoint 8 on), from the hand."""


def carry_plan(tcp_world_m: np.ndarray, yaw: float = 0.0) -> np.ndarray:
    """``(16, 5)``: the grasp sequence of a pick point where the hand is, at its yaw
    (normalised); its waypoints from ``CARRY_FROM`` on lift, carry to the box and open."""
    w = grasp_sequence_world(tcp_world_m, tcp_world_m)
    return with_schedule(world_to_normalised(w).astype(np.float32), yaw)


def hold_plan(start_world_m: np.ndarray, yaw: float) -> np.ndarray:
    """``(16, 5)``: wait at ``start_world_m`` with the gripper open, at ``yaw`` (normalised)."""
    hold = np.r_[world_to_normalised(start_world_m), yaw, GRIPPER_OPEN].astype(np.float32)
    return np.repeat(hold[None], HORIZON, axis=0)


def yaw_source(name: str) -> int:
    """The index of a yaw source (:data:`grasp_mars.data.features.YAW_SOURCES`)."""
    from grasp_mars.data.features import YAW_SOURCES

    return YAW_SOURCES.index(name)


@dataclass
class Plan:
    """What a scripted policy plans: the sequence, what it picks and how its yaw was chosen."""

    seq: np.ndarray
    """``(16, 5)`` float32 normalised actions."""
    target: str | None = None
    """What it picks (the oracle's object name), for its failure memory; None: nothing named."""
    yaw_source: str = "fixed"
    """How its yaw was chosen (a name of ``YAW_SOURCES``)."""


@dataclass
class _Planned:
    """One plan in a :class:`PlanFollower`'s queue."""

    start: int
    """Its first waypoint's place in the queue."""
    target: str | None
    """What it picks (the oracle's object name), for its failure memory."""
    first: int = 0
    """Its first waypoint in the 4-phase layout (``CARRY_FROM`` for a carry alone)."""
    attempted: bool = False
    success: bool = False


class PlanFollower(ABC):
    """A scripted policy's plans, followed across observations (see the module docstring).

    The plans queue up: when what is left of the current one is shorter than a sequence, the
    next one (planned now, from the end of the current one) fills the sequence, so a short
    interval wastes no waypoint. Subclasses make a :class:`Plan` with ``plan(obs,
    start_world_m, start_yaw, busy)`` (from where the queue ends, at the hand's yaw there,
    normalised; ``busy``: what the plans still queued pick); the round loop's ``feedback`` says
    how many waypoints ran, and ``plan_done(target, attempted, success)`` is called when a plan
    has run to its end. ``yaw_sources()`` says how the yaw of each waypoint of the last
    sequence was chosen (the recorder writes it)."""

    def _start(self) -> None:
        self._queue = PlanQueue()
        self._sources = np.zeros(0, dtype=np.int64)
        """How the yaw of each queued waypoint was chosen."""
        self._plans: list[_Planned] = []

    @abstractmethod
    def plan(self, obs, start_world_m: np.ndarray, start_yaw: float, busy: set) -> Plan:
        """The next plan from ``start_world_m`` at the normalised yaw ``start_yaw``."""

    def plan_done(self, target: str | None, attempted: bool, success: bool) -> None:
        """A plan ran to its end (``attempted``: it closed the gripper); an optional hook."""
        return None

    def _push(self, plan: Plan, first: int = 0) -> None:
        self._plans.append(_Planned(len(self._queue), plan.target, first))
        self._queue.push(plan.seq[first:])
        source = np.full(HORIZON - first, yaw_source(plan.yaw_source), dtype=np.int64)
        self._sources = np.concatenate([self._sources, source])

    plan_after_release = False
    """Plan the next grasp only once what is queued no longer closes or opens the gripper; until
    then the window holds the last queued waypoint (see ``OracleConfig.plan_after_release``)."""

    def select_sequence(self, obs) -> np.ndarray:
        """``(16, 5)`` float32 normalised actions: what is left of the queued plans, the next
        plan appended when that is shorter than 16 (with ``plan_after_release``, once what is
        left no longer acts the gripper; the window holds its last waypoint until then)."""
        hand_yaw = float(yaw_to_normalised(obs.tcp_yaw_rad)) if wrist_of(obs) else 0.0
        queue = self._queue
        if not len(queue.rest) and obs.gripper_closed:  # holding, or not: carry
            self._push(Plan(carry_plan(obs.tcp_world_m, hand_yaw), None, "hand"), CARRY_FROM)
        while len(queue.rest) < HORIZON:
            if self.plan_after_release and gripper_acts_ahead(
                queue.rest[:, -1], obs.gripper_closed
            ):
                return queue.window()
            if len(queue):
                last = queue.waypoints[-1]
                start, yaw = normalised_to_world(last[:3]), last[YAW_INDEX]
            else:
                start, yaw = obs.tcp_world_m, hand_yaw
            busy = {p.target for p in self._plans if p.target is not None}
            self._push(self.plan(obs, start, float(yaw), busy))
        return queue.window()

    def yaw_sources(self) -> np.ndarray:
        """``(16,)`` int64: how the yaw of each waypoint of the last sequence was chosen (an
        index into :data:`grasp_mars.data.features.YAW_SOURCES`; "hand" for a hold)."""
        out = self._sources[self._queue.done : self._queue.done + HORIZON]
        return np.r_[out, np.full(HORIZON - len(out), yaw_source("hand"))].astype(np.int64)

    def feedback(self, result) -> None:
        """Count the waypoints that ran, credit each plan with its close and its success, and
        end the plans that have run out."""
        base = self._queue.done
        self._queue.advance(int(result.record.valid.sum()))
        closes = base + np.flatnonzero(result.record.gripper_stop & result.record.gripper_closed)
        for plan in self._plans:
            span = (plan.start, self._end(plan))
            plan.attempted |= any(span[0] <= c < span[1] for c in closes)
            if result.success_at is not None:
                plan.success |= span[0] <= base + result.success_at < span[1]
        while self._plans and self._end(self._plans[0]) <= self._queue.done:
            done = self._plans.pop(0)
            self.plan_done(done.target, done.attempted, done.success)
        if not self._plans:
            self._start()

    def _end(self, plan: _Planned) -> int:
        return plan.start + HORIZON - plan.first


def wrist_of(obs) -> bool:
    """Whether the hand observed can turn its wrist (an observation that does not say can)."""
    return bool(getattr(obs, "wrist", True))


def on_table(obj) -> bool:
    """An object still in the workspace, by the cell's rule (a heightmap blob, which has no
    ``position_world_m``, always is)."""
    pos = getattr(obj, "position_world_m", None)
    return pos is None or in_workspace(pos)


IN_HAND_M = 0.06
"""With the gripper closed, an object whose centre is this close to the hand is in it."""


def in_hand(obj, obs) -> bool:
    """Whether ``obj`` is what a closed gripper holds (privileged objects only)."""
    pos = getattr(obj, "position_world_m", None)
    if pos is None or not getattr(obs, "gripper_closed", False):
        return False
    return bool(np.linalg.norm(np.asarray(pos) - obs.tcp_world_m) < IN_HAND_M)


@dataclass
class OracleConfig:
    """The privileged scripted policy."""

    max_width_m: float = 0.075
    """Widest slab (between the jaws) it will try to grasp."""
    plan_after_release: bool = True
    """Under intermittent control, plan the next grasp only once what is queued no longer closes
    or opens the gripper (the object in hand is released): the scene it then reads has settled
    after the lift, instead of showing the neighbours the lift is still dragging; until then
    the arm holds where the queue ends. The same under the protocol, where every plan runs
    whole. false: plan as soon as what is queued is shorter than a sequence."""


class OraclePolicy(PlanFollower):
    name = "oracle"

    def __init__(self, config: OracleConfig | None = None):
        self.config = config or OracleConfig()
        self.plan_after_release = self.config.plan_after_release
        self.failures: dict[str, int] = {}
        self._start()

    def reset(self, rng: np.random.Generator) -> None:
        self.failures: dict[str, int] = {}
        self._start()

    def plan_done(self, target: str | None, attempted: bool, success: bool) -> None:
        """Remember objects it failed to grasp: the oracle tries the others first."""
        if attempted and not success and target is not None:
            self.failures[target] = self.failures.get(target, 0) + 1

    def choose(self, obs, busy: set = frozenset()) -> GraspCandidate | None:
        """The object to pick among those in the workspace (not yet in the box, say) and not
        ``busy`` (picked by a plan still queued)."""
        away = {o.name for o in obs.objects if not on_table(o) or in_hand(o, obs)}
        away |= set(busy)
        cands = [c for c in grasp_candidates(obs.objects, wrist_of(obs)) if c.name not in away]
        if not cands:
            return None
        fits = [c for c in cands if c.width_m <= self.config.max_width_m]

        def key(c):  # fewest failures so far, least obstructed, then the highest
            return (-self.failures.get(c.name, 0), -c.obstruction, c.top_z_m)

        return max(fits or cands, key=key)

    def plan(self, obs, start_world_m, start_yaw=0.0, busy=frozenset()) -> Plan:
        """The grasp sequence for the object it chooses, the jaws at its grasp's yaw."""
        c = self.choose(obs, busy)
        if c is None:  # nothing left to pick (or it is in hand): wait where the queue ends
            return Plan(hold_plan(start_world_m, start_yaw), None, "hand")
        seq = grasp_plan(start_world_m, c.pick_world_m, c.yaw_rad)
        return Plan(seq, c.name, "axis" if wrist_of(obs) else "fixed")


@dataclass
class RandomConfig:
    """The random policy that records datasets."""

    pick: str = "uniform"
    """uniform | depth | mix. uniform picks (x, y) uniformly over the workspace and z in
    [MIN_TCP_Z_M, max_pick_z_m]; depth picks among depth pixels above the table, with the TCP
    GRASP_DEPTH_M below that surface; mix picks uniformly in a share uniform_fraction of the
    interactions and by depth (with pick_jitter_m) in the others, so that the data holds
    misses near and far from objects next to the depth picks' mostly good grasps (a critic
    learns what a grasp point is worth only from both)."""
    uniform_fraction: float = 0.3
    """Probability that an interaction picks uniformly (pick=mix only)."""
    pick_jitter_m: float = 0.0
    """Std of a Gaussian xy offset added to each depth pick (depth and mix), so near misses are
    recorded too; 0 = none (and no random draw)."""
    max_pick_z_m: float = 0.08
    """Highest pick point for the uniform variant (objects are at most ~8 cm tall)."""
    waypoint_noise_m: float = 0.01
    """Std of the noise added to the waypoints (never to the pick and release points), so the
    recorded sequences cover more than one path shape."""
    noise: str = "smooth"
    """smooth (the approach half and the carry half each bow by one Gaussian offset per axis,
    shaped as a half sine that vanishes at the start, the pick point and the release) | iid
    (independent noise on every waypoint, jittery paths)."""
    yaw_uniform_fraction: float = 0.3
    """With a turning wrist, the probability that a depth pick's yaw is drawn uniformly over the
    half turn; the others take the local axis of the depth points around the pick point (the
    jaws across their narrowest second-moment axis, within yaw_radius_m) plus Gaussian noise
    (yaw_noise_rad), so the data hold good and bad yaws at every kind of pick. A uniform pick's
    yaw is always uniform. The frame's yaw_source records which."""
    yaw_noise_rad: float = 0.35
    """Std of the noise on a depth pick's axis yaw (0.35 rad = 20 degrees)."""
    yaw_radius_m: float = 0.03
    """Radius (xy) of the depth points around a depth pick whose second moments give its axis."""


def _smooth_noise_shape() -> np.ndarray:
    """``(HORIZON, 2)``: waypoint weights of the approach-half and carry-half offsets."""
    shape = np.zeros((HORIZON, 2))
    half = HORIZON // 2
    t = (np.arange(half) + 1) / half  # waypoint i of a half sits at t = (i + 1) / half
    shape[:half, 0] = np.sin(np.pi * t)
    shape[half:, 1] = np.sin(np.pi * t)
    return shape


SMOOTH_NOISE_SHAPE = _smooth_noise_shape()


class RandomPolicy(PlanFollower):
    name = "random"

    def __init__(self, config: RandomConfig | None = None):
        self.config = config or RandomConfig()
        if self.config.pick not in ("uniform", "depth", "mix"):
            raise ValueError(f"policy.pick must be uniform, depth or mix, got {self.config.pick!r}")
        if not 0.0 <= self.config.uniform_fraction <= 1.0:
            raise ValueError(
                f"policy.uniform_fraction must be in [0, 1], got {self.config.uniform_fraction}"
            )
        if not self.config.pick_jitter_m >= 0.0:
            raise ValueError(f"policy.pick_jitter_m must be >= 0, got {self.config.pick_jitter_m}")
        if self.config.noise not in ("smooth", "iid"):
            raise ValueError(f"policy.noise must be smooth or iid, got {self.config.noise!r}")
        if not 0.0 <= self.config.yaw_uniform_fraction <= 1.0:
            raise ValueError(
                "policy.yaw_uniform_fraction must be in [0, 1], "
                f"got {self.config.yaw_uniform_fraction}"
            )
        for name in ("yaw_noise_rad", "yaw_radius_m"):
            value = getattr(self.config, name)
            if not (np.isfinite(value) and value >= 0.0):
                raise ValueError(f"policy.{name} must be >= 0, got {value}")
        self.rng = np.random.default_rng(0)
        self._start()

    def reset(self, rng: np.random.Generator) -> None:
        self.rng = rng
        self._start()

    def pick_point(self, obs) -> np.ndarray:
        """A pick point ``(3,)`` (world, m) drawn as ``pick`` says."""
        return self.pick(obs)[0]

    def pick(self, obs) -> tuple[np.ndarray, np.ndarray | None]:
        """A pick point and, for a depth pick, the xy ``(N, 2)`` of the depth points within
        ``yaw_radius_m`` of the pixel it was drawn at (None for a uniform pick)."""
        lo = np.asarray(WORKSPACE_ORIGIN_WORLD_M)
        by_depth = self.config.pick == "depth"
        if self.config.pick == "mix":
            by_depth = self.rng.random() >= self.config.uniform_fraction
        if by_depth:
            pts = depth_to_points_world(obs.depth_m, obs.intrinsics, obs.T_world_cam).reshape(-1, 3)
            inside = (
                (pts[:, 2] > TABLE_TOP_Z_M + 0.01)
                & np.all(pts[:, :2] >= lo[:2], axis=1)
                & np.all(pts[:, :2] <= lo[:2] + WORKSPACE_SIZE_M, axis=1)
            )
            if inside.any():
                p = pts[self.rng.choice(np.flatnonzero(inside))].copy()
                near = pts[inside][
                    np.linalg.norm(pts[inside, :2] - p[:2], axis=1) <= self.config.yaw_radius_m
                ]
                p[2] = max(p[2] - GRASP_DEPTH_M, MIN_TCP_Z_M)
                if self.config.pick_jitter_m > 0:
                    p[:2] += self.rng.normal(0.0, self.config.pick_jitter_m, size=2)
                    p[:2] = np.clip(p[:2], lo[:2], lo[:2] + WORKSPACE_SIZE_M)
                return p, near[:, :2]
        xy = lo[:2] + self.rng.uniform(0.0, WORKSPACE_SIZE_M, size=2)
        z = self.rng.uniform(MIN_TCP_Z_M, self.config.max_pick_z_m)
        return np.array([xy[0], xy[1], z]), None

    def draw_yaw(self, near_xy: np.ndarray | None) -> tuple[float, str]:
        """A normalised yaw for a pick and how it was drawn (``RandomConfig.yaw_*``)."""
        share = self.config.yaw_uniform_fraction
        if near_xy is None or len(near_xy) < 3 or self.rng.random() < share:
            return float(self.rng.uniform(-1.0, 1.0)), "uniform"
        yaw = principal_yaw(near_xy) + self.rng.normal(0.0, self.config.yaw_noise_rad)
        return float(yaw_to_normalised(yaw)), "axis_noise"

    def plan(self, obs, start_world_m, start_yaw=0.0, busy=frozenset()) -> Plan:
        pick, near = self.pick(obs)
        yaw, source = self.draw_yaw(near) if wrist_of(obs) else (0.0, "fixed")
        w = grasp_sequence_world(start_world_m, pick)
        sigma = self.config.waypoint_noise_m
        if self.config.noise == "iid":
            noise = self.rng.normal(0.0, sigma, size=w.shape)
            noise[[7, 15]] = 0.0
        else:
            noise = SMOOTH_NOISE_SHAPE[:, :, None] * self.rng.normal(0.0, sigma, size=(1, 2, 3))
            noise = noise.sum(axis=1)
        seq = np.clip(world_to_normalised(w + noise), -1.0, 1.0).astype(np.float32)
        return Plan(with_schedule(seq, yaw), None, source)
