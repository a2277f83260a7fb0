"""Where a lerobot policy puts its grasp point on the held-out interactions (the last 10 % of
episodes, as the report's diagnostics): xy distance to the nearest object, the share within
1.5 cm, the error to the recorded successes and the spread of its points, against the recorded
picks. ``grasp-mars-reproduce`` reads it for every lerobot row (summary.json
``lerobot_grasp_points``; the report's "Where lerobot's policies grasp").

The encoded dataset gives the held-out split and the privileged object positions (read here
only, never by a policy); the dataset gives the depth the policy sees.
"""

from __future__ import annotations

from pathlib import Path
from types import SimpleNamespace

import numpy as np

from grasp_mars.analysis.diagnostics import GRASP_WAYPOINT, ON_OBJECT_CM, dist_cm


def _stats(points: np.ndarray, objs, recorded: np.ndarray, ok: np.ndarray) -> dict:
    d = dist_cm(points, objs)
    err = np.linalg.norm(points - recorded, axis=1)[ok] * 100
    return {
        "nearest_object_xy_cm": float(np.nanmean(d)),
        "within_1_5cm": float(np.nanmean(d < ON_OBJECT_CM)),
        "error_to_recorded_successes_cm": float(err.mean()) if ok.any() else float("nan"),
        "xy_spread_cm": float(points[:, :2].std(0).mean() * 100),
    }


def lerobot_grasp_points(dataset: str | Path, encoded: str | Path, folders: list[str]) -> dict:
    """Per lerobot policy folder, and for the recorded picks (``"recorded"``), the grasp
    points' statistics on the held-out interactions (10 % of episodes)."""
    from grasp_mars.control.action_space import normalised_to_world
    from grasp_mars.data import features as F
    from grasp_mars.data.chunks import load_chunks, split_by_episode
    from grasp_mars.data.loading import read_columns
    from grasp_mars.perception.probe import objects_xy
    from grasp_mars.policies.lerobot_chunk import LerobotChunkPolicy

    chunks, cols = load_chunks(encoded, (F.OBJECTS,))
    _, val = split_by_episode(chunks.episode, 0.1)
    starts = chunks.start[val]
    raw = read_columns(dataset, [F.DEPTH, F.EE_POS, F.GRIPPER], frames=starts)
    objs = objects_xy(cols[F.OBJECTS][starts], max_z_m=0.12)
    ok = chunks.success[val].astype(bool)
    recorded = normalised_to_world(chunks.actions[val, GRASP_WAYPOINT])
    out = {"held_out_interactions": int(len(val)), "recorded": _stats(recorded, objs, recorded, ok)}
    for folder in folders:
        policy = LerobotChunkPolicy(folder)
        policy.reset(np.random.default_rng(0))
        points = []
        for i in range(len(val)):
            obs = SimpleNamespace(
                depth_m=raw[F.DEPTH][i],
                tcp_world_m=raw[F.EE_POS][i],
                gripper_closure=float(np.ravel(raw[F.GRIPPER][i])[0]),
            )
            seq = policy.select_sequence(obs)
            points.append(normalised_to_world(seq[GRASP_WAYPOINT, :3][None])[0])
        out[str(folder)] = _stats(np.array(points), objs, recorded, ok)
    return out
