"""Where lerobot policies put their grasp point on the held-out interactions (the last
10 % of episodes, as the report's diagnostics): xy distance to the nearest object, share within
1.5 cm, against the recorded picks.

    python scripts/lerobot_grasp_points.py DATASET ENCODED_DATASET PRETRAINED_MODEL...

The encoded dataset gives the held-out split and the privileged object positions (read here
only, never by a policy); the dataset gives the depth the policy sees."""

import sys
from types import SimpleNamespace

import numpy as np

from grasp_mars.analysis.diagnostics import GRASP_WAYPOINT
from grasp_mars.control.action_space import normalised_to_world
from grasp_mars.data import features as F
from grasp_mars.data.chunks import load_chunks, split_by_episode
from grasp_mars.data.loading import read_columns
from grasp_mars.perception.probe import objects_xy
from grasp_mars.policies.lerobot_chunk import LerobotChunkPolicy

data, encoded, *folders = sys.argv[1:]
chunks, cols = load_chunks(encoded, (F.ENV_STATE,))
_, val = split_by_episode(chunks.episode, 0.1)
starts = chunks.start[val]
raw = read_columns(data, [F.DEPTH, F.EE_POS, F.GRIPPER], frames=starts)
objs = objects_xy(cols[F.ENV_STATE][starts], max_z_m=0.12)


def dist_cm(points):
    return np.array(
        [
            np.linalg.norm(o - p[:2], axis=1).min() * 100 if len(o) else np.nan
            for p, o in zip(points, objs, strict=True)
        ]
    )


ok = chunks.success[val].astype(bool)
rec = normalised_to_world(chunks.actions[val, GRASP_WAYPOINT])
d = dist_cm(rec)
print(
    f"held-out {len(val)}; recorded picks: nearest {np.nanmean(d):.2f} cm, within 1.5 cm "
    f"{np.nanmean(d < 1.5):.3f}, success {ok.mean():.3f}"
)
for f in folders:
    pol = LerobotChunkPolicy(f)
    pol.reset(np.random.default_rng(0))
    pts = []
    for i in range(len(val)):
        obs = SimpleNamespace(
            depth_m=raw[F.DEPTH][i],
            tcp_world_m=raw[F.EE_POS][i],
            gripper_closure=float(np.ravel(raw[F.GRIPPER][i])[0]),
        )
        pts.append(normalised_to_world(pol.select_sequence(obs)[GRASP_WAYPOINT][None])[0])
    pts = np.array(pts)
    d = dist_cm(pts)
    err = np.linalg.norm(pts - rec, axis=1)[ok].mean() * 100
    spread = pts[:, :2].std(0).mean() * 100
    print(
        f"{f}: nearest {np.nanmean(d):.2f} cm, within 1.5 cm {np.nanmean(d < 1.5):.3f}, "
        f"error to recorded successes {err:.2f} cm, xy spread of its points {spread:.2f} cm "
        f"(recorded {rec[:, :2].std(0).mean() * 100:.2f})"
    )
