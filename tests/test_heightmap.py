"""The top-down heightmap: where the side view's points land, and how a map is read."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from grasp_mars.constants import WORKSPACE_ORIGIN_WORLD_M, WORKSPACE_SIZE_M
from grasp_mars.geometry import CameraConfig, camera_intrinsics, camera_pose, pixel_rays_world
from grasp_mars.perception.heightmap import Heightmap


def _scene_depth(cam: CameraConfig, box=None) -> np.ndarray:
    """Depth of the table plane z = 0 and of an axis-aligned box ``(x0, x1, y0, y1, top)``
    standing on it, by ray casting (slab method)."""
    t = camera_pose(cam)
    rays = pixel_rays_world(camera_intrinsics(cam), t, cam.height, cam.width)
    eye = t[:3, 3]
    with np.errstate(divide="ignore", invalid="ignore"):
        depth = np.where(rays[..., 2] < 0, -eye[2] / rays[..., 2], np.inf)
        if box is not None:
            lo, hi = np.array([box[0], box[2], 0.0]), np.array([box[1], box[3], box[4]])
            t0, t1 = (lo - eye) / rays, (hi - eye) / rays
            near = np.minimum(t0, t1).max(-1)
            far = np.maximum(t0, t1).min(-1)
            depth = np.where((near < far) & (near > 0), np.minimum(near, depth), depth)
    return np.minimum(depth, cam.far_m).astype(np.float32)


def test_flat_table_is_zero_and_a_box_stands_where_it_is():
    cam = CameraConfig()
    hm = Heightmap(cam, cells=48)
    flat = hm(_scene_depth(cam))
    assert flat.shape == (2, 48, 48)
    assert float(flat[0].abs().max()) < 1e-4  # the table, everywhere
    assert 0.25 < float(flat[1].mean()) < 0.6  # about a third of the cells get a point
    ox, oy = WORKSPACE_ORIGIN_WORLD_M[:2]
    box = (ox + 0.10, ox + 0.16, oy + 0.20, oy + 0.26, 0.04)  # 6 x 6 cm, 4 cm tall
    m = hm(_scene_depth(cam, box))
    cell = WORKSPACE_SIZE_M / 48
    i0, i1 = int(0.10 / cell) + 2, int(0.16 / cell) - 2  # 2 cells in from the edges, where
    j0, j1 = int(0.20 / cell) + 2, int(0.26 / cell) - 2  # the side faces' points are lower
    inside = m[0, i0:i1, j0:j1]
    assert float(inside.median()) == pytest.approx(0.04, abs=1e-4)
    assert float(inside.min()) > 0.035  # the holes between the view's rows are filled
    assert float(Heightmap(cam, fill=False)(_scene_depth(cam, box))[0, i0:i1, j0:j1].min()) == 0
    far = m[0].clone()
    far[i0 - 4 : i1 + 4, j0 - 4 : j1 + 4] = 0.0  # the box and a fill cell around it
    assert float(far.abs().max()) < 1e-4
    # the camera looks from +x: the box hides the table cells just behind it (lower x)
    assert float(m[1, i0 - 6 : i0 - 3, j0:j1].mean()) < 0.5 * float(flat[1].mean())
    batch = hm(np.stack([_scene_depth(cam), _scene_depth(cam, box)]))
    assert torch.equal(batch[1], m) and torch.equal(batch[0], flat)


def test_grid_coords_read_the_cell_under_a_world_point():
    hm = Heightmap(cells=8)
    values = torch.arange(64, dtype=torch.float32).reshape(1, 1, 8, 8)  # value = 8 * i + j
    cell = WORKSPACE_SIZE_M / 8
    ox, oy = WORKSPACE_ORIGIN_WORLD_M[:2]
    ij = torch.tensor([[0, 0], [3, 5], [7, 1]])
    xy = torch.stack([ox + (ij[:, 0] + 0.5) * cell, oy + (ij[:, 1] + 0.5) * cell], -1).float()
    g = hm.grid_coords(xy)
    read = torch.nn.functional.grid_sample(values, g[None, :, None], align_corners=False)
    want = (8 * ij[:, 0] + ij[:, 1]).float().tolist()
    assert read.flatten().tolist() == pytest.approx(want, abs=1e-4)


def test_bad_cells_are_refused():
    with pytest.raises(ValueError, match="cells"):
        Heightmap(cells=0)
