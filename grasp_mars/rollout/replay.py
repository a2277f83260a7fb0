"""Rerun replays (``.rrd``) of rounds as they run (:class:`RoundReplay`, an observer of the
round loop) and of recorded episodes (:func:`log_episode`); the only module that imports Rerun.

Entity paths (timeline ``sim_time``, seconds of the round, and ``interaction``):

* ``world/table``, ``world/box``: the static cell;
* ``world/objects/NAME``: each object's hull points, at every observation and after every
  interaction (objects that left the table disappear);
* ``world/plan``: the commanded waypoints of the current sequence (points and line);
* ``world/hand``: the executed hand path (the 30 Hz TCP path of each sequence);
* ``camera/depth``: the depth image the policy saw at each observation;
* ``gripper/closure``: measured closure after each waypoint; ``gripper/command``: the
  commanded state (1 closed, 0 open) after each waypoint;
* ``metrics/reward``, ``metrics/running_gsr``: per interaction.

Tests read the files back with ``rerun.dataframe``.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from grasp_mars.constants import (
    BOX_CENTER_WORLD_M,
    BOX_INNER_HALF_EXTENT_M,
    HAND_DIM,
    WORKSPACE_ORIGIN_WORLD_M,
    WORKSPACE_SIZE_M,
    YAW_INDEX,
)
from grasp_mars.control.action_space import normalised_to_world, normalised_to_yaw
from grasp_mars.reward import frame_rewards
from grasp_mars.rollout.loop import RoundObserver


def _recording(path: Path, name: str):
    import rerun as rr

    rec = rr.RecordingStream("grasp_mars", recording_id=name)
    path.parent.mkdir(parents=True, exist_ok=True)
    rec.save(str(path))
    lo = np.asarray(WORKSPACE_ORIGIN_WORLD_M)
    size = WORKSPACE_SIZE_M
    rec.log(
        "world/table",
        rr.Boxes3D(
            centers=[[lo[0] + size / 2, lo[1] + size / 2, -0.005]],
            half_sizes=[[size / 2, size / 2, 0.005]],
        ),
        static=True,
    )
    h = BOX_INNER_HALF_EXTENT_M
    rec.log(
        "world/box",
        rr.Boxes3D(
            centers=[[BOX_CENTER_WORLD_M[0], BOX_CENTER_WORLD_M[1], 0.03]],
            half_sizes=[[h, h, 0.03]],
        ),
        static=True,
    )
    return rec


class RoundReplay(RoundObserver):
    """A round loop observer for one round: logs as the round runs, then ``close()``."""

    def __init__(self, cell, path: str | Path, name: str):
        import rerun as rr

        self.rr = rr
        self.cell = cell
        self.path = Path(path)
        self.rec = _recording(self.path, name)
        self.attempts = self.successes = 0
        self.known: set[str] = set()
        self.i = 0
        self.t0 = cell.world.sim_time_s - cell.round_time_s

    def _time(self, t_abs: float) -> None:
        self.rec.set_time("sim_time", duration=float(t_abs - self.t0))
        self.rec.set_time("interaction", sequence=self.i)

    def _objects(self, objects) -> None:
        rr = self.rr
        present = set()
        for o in objects:
            present.add(o.name)
            self.rec.log(f"world/objects/{o.name}", rr.Points3D(o.vertices_world_m, radii=0.002))
        for gone in self.known - present:
            self.rec.log(f"world/objects/{gone}", rr.Clear(recursive=True))
        self.known |= present

    def on_interaction(self, obs, seq, mask, res) -> None:
        rr = self.rr
        self._time(obs.sim_time_s)
        self.rec.log("camera/depth", rr.DepthImage(np.asarray(obs.depth_m), meter=1.0))
        self._objects(obs.objects)
        valid = res.record.valid
        plan = normalised_to_world(np.asarray(seq, dtype=np.float64)[:, :HAND_DIM])[valid]
        self.rec.log("world/plan", rr.Points3D(plan, radii=0.004), rr.LineStrips3D([plan]))
        rec = res.record
        for t, c, closed in zip(
            rec.sim_time_s[valid],
            rec.gripper_closure[valid],
            rec.gripper_closed[valid],
            strict=True,
        ):
            self._time(t)
            self.rec.log("gripper/closure", rr.Scalars(float(c)))
            self.rec.log("gripper/command", rr.Scalars(float(closed)))
        if len(rec.path_world_m):
            self._time(rec.path_time_s[-1])
            self.rec.log("world/hand", rr.LineStrips3D([rec.path_world_m]))
        self.attempts += res.attempted
        self.successes += res.success
        executed = np.flatnonzero(valid)
        succ_k = int(np.searchsorted(executed, res.success_at)) if res.success else None
        r = frame_rewards(np.asarray(seq)[executed], succ_k, len(res.removed), len(res.lost))
        self._time(rec.end_time_s)
        self.rec.log("metrics/reward", rr.Scalars(float(r.sum())))
        self.rec.log(
            "metrics/running_gsr",
            rr.Scalars(self.successes / self.attempts if self.attempts else 0.0),
        )
        self._objects(self.cell.objects_state())
        self.i += 1

    def close(self) -> None:
        self.rec.flush()
        self.rec.disconnect()


def log_episode(
    path: Path,
    name: str,
    sim_time_s: np.ndarray,
    fresh: np.ndarray,
    depth_m: np.ndarray,
    objects_world_m: list[np.ndarray],
    hand_world_m: np.ndarray,
    action: np.ndarray,
    gripper_closure: np.ndarray,
    reward: np.ndarray,
) -> Path:
    """An ``.rrd`` of one recorded episode of ``T`` frames: ``sim_time_s (T,)``, ``fresh (T,)``
    bool, ``depth_m (T, H, W)`` (logged at fresh frames), ``objects_world_m`` (T arrays of
    object centres), ``hand_world_m (T, 3)``, normalised ``action (T, 4)`` (hand target and
    gripper command),
    ``gripper_closure (T,)`` and ``reward (T,)``."""
    import rerun as rr

    rec = _recording(path, name)
    t = sim_time_s - sim_time_s[0]
    for k in range(len(t)):
        rec.set_time("sim_time", duration=float(t[k]))
        rec.set_time("frame", sequence=k)
        if fresh[k]:
            rec.log("camera/depth", rr.DepthImage(depth_m[k], meter=1.0))
            rec.log("world/objects", rr.Points3D(objects_world_m[k], radii=0.01))
        rec.log("world/hand", rr.LineStrips3D([hand_world_m[: k + 1]]))
        target = normalised_to_world(action[k, :HAND_DIM].astype(np.float64))
        rec.log("world/plan", rr.Points3D([target], radii=0.004))
        rec.log("gripper/closure", rr.Scalars(float(gripper_closure[k])))
        rec.log("gripper/command", rr.Scalars(float(action[k, -1] > 0)))
        rec.log("gripper/yaw", rr.Scalars(float(normalised_to_yaw(action[k, YAW_INDEX]))))
        rec.log("metrics/reward", rr.Scalars(float(reward[k])))
    rec.flush()
    rec.disconnect()
    return path
