"""A top-down heightmap of the workspace from the one side-view depth image (ravens'
``get_heightmap``, VPG's re-projection): back-project every pixel with the camera's intrinsics
and pose, keep the highest point per cell of a regular grid over the 30 cm workspace floor, and
mark the cells the camera saw no point in (behind tall objects, or between the far rows'
pixels). Torch, batched, differentiable nowhere (it is an input transform).

Two channels per cell: the height above the table in metres and the seen mask. At 64 x 64
pixels about a third of the 48 x 48 cells receive a point (the side view's rows are sparse
along x), so by default an unseen cell with seen neighbours takes their mean height (``fill``);
a cell with none stays 0; the mask still says which cells were seen.
Row ``i`` is world x (away from the arm's base), column ``j`` world y; cell ``(i, j)`` covers
``x0 + i * cell .. x0 + (i + 1) * cell`` and the same in y, with ``(x0, y0)`` the workspace
origin. :meth:`Heightmap.grid_coords` maps world points to ``grid_sample`` coordinates of that
map, so a critic can read it (or a feature map computed from it) at a grasp point.

Why: whether an object lies under a grasp point is a local reading of the scene, and in a
top-down map it is the same reading everywhere (translation-equivariant), which a small CNN
learns from about a thousand grasps (``../shared/research/grasp-learning.md``); in the side
view the same object changes size and shape with its distance to the camera.
"""

from __future__ import annotations

import numpy as np
import torch
from torch import Tensor

from grasp_mars.constants import TABLE_TOP_Z_M, WORKSPACE_ORIGIN_WORLD_M, WORKSPACE_SIZE_M
from grasp_mars.geometry import CameraConfig, camera_intrinsics, camera_pose, pixel_rays_world

HEIGHTMAP_CELLS = 48
"""Cells per side: 6.25 mm cells over the 30 cm workspace, about one depth pixel at its centre."""
MIN_BLOB_HEIGHT_M = 0.01
"""Heightmap cells at least this high above the table belong to an object."""
MIN_BLOB_CELLS = 3
"""Smaller blobs are noise."""


def blob_cells(heights: np.ndarray) -> list[tuple[np.ndarray, np.ndarray]]:
    """The ``(rows, columns)`` of each connected blob of at least ``MIN_BLOB_CELLS`` cells
    ``MIN_BLOB_HEIGHT_M`` above the table in a heightmap ``(cells, cells)`` (metres)."""
    from scipy import ndimage

    labels, n = ndimage.label(np.asarray(heights) > MIN_BLOB_HEIGHT_M)
    out = []
    for k in range(1, n + 1):
        ii, jj = np.nonzero(labels == k)
        if len(ii) >= MIN_BLOB_CELLS:
            out.append((ii, jj))
    return out


class Heightmap:
    """``depth (B, H, W)`` in metres -> ``(B, 2, cells, cells)`` float32: height above the
    table (m) and the seen mask (1 or 0)."""

    def __init__(
        self, camera: CameraConfig | None = None, cells: int = HEIGHTMAP_CELLS, fill: bool = True
    ):
        cam = camera or CameraConfig()
        cam.validate()
        if cells < 1:
            raise ValueError(f"heightmap cells must be >= 1, got {cells}")
        self.camera, self.cells, self.fill = cam, cells, fill
        t = camera_pose(cam)
        rays = pixel_rays_world(camera_intrinsics(cam), t, cam.height, cam.width)
        self.rays = torch.as_tensor(rays.reshape(-1, 3), dtype=torch.float64)
        self.eye = torch.as_tensor(t[:3, 3], dtype=torch.float64)
        self.origin = np.asarray(WORKSPACE_ORIGIN_WORLD_M[:2], dtype=np.float64)
        self.cell_m = WORKSPACE_SIZE_M / cells

    def __call__(self, depth: Tensor | np.ndarray) -> Tensor:
        d = torch.as_tensor(np.asarray(depth) if not torch.is_tensor(depth) else depth)
        squeeze = d.dim() == 2
        d = d.reshape(-1, self.camera.height * self.camera.width).to(torch.float64).cpu()
        b, n = d.shape
        pts = self.eye + d[..., None] * self.rays  # (B, HW, 3) world
        ix = torch.floor((pts[..., 0] - self.origin[0]) / self.cell_m).long()
        iy = torch.floor((pts[..., 1] - self.origin[1]) / self.cell_m).long()
        c = self.cells
        valid = (
            (ix >= 0)
            & (ix < c)
            & (iy >= 0)
            & (iy < c)
            & (d < self.camera.far_m * 0.999)  # the far plane is where nothing was hit
            & (pts[..., 2] > TABLE_TOP_Z_M - 0.01)
        )
        flat = torch.arange(b)[:, None] * c * c + ix * c + iy
        z = (pts[..., 2] - TABLE_TOP_Z_M).clamp_min(0.0)
        top = torch.full((b * c * c,), -1.0, dtype=torch.float64)
        top = top.scatter_reduce(0, flat[valid], z[valid], reduce="amax")
        top = top.reshape(b, c, c)
        seen = (top >= 0).to(torch.float64)
        height = top.clamp_min(0.0)
        if self.fill:  # an unseen cell with seen neighbours takes their mean height
            h4, s4 = (height * seen)[:, None], seen[:, None]
            num = torch.nn.functional.avg_pool2d(h4, 3, 1, 1, count_include_pad=False)[:, 0]
            den = torch.nn.functional.avg_pool2d(s4, 3, 1, 1, count_include_pad=False)[:, 0]
            hole = (seen == 0) & (den > 0)
            height = torch.where(hole, num / den.clamp_min(1e-9), height)
        out = torch.stack([height, seen], 1).to(torch.float32)
        return out[0] if squeeze else out

    def grid_coords(self, xy_world: Tensor) -> Tensor:
        """World ``(..., 2)`` x, y in metres -> ``grid_sample`` coordinates ``(..., 2)`` of the
        map (x = column = world y, y = row = world x; -1 and 1 at the workspace's edges)."""
        o = torch.as_tensor(self.origin, dtype=xy_world.dtype, device=xy_world.device)
        u = (xy_world - o) / WORKSPACE_SIZE_M * 2.0 - 1.0  # (..., 2) in world (x, y) order
        return u.flip(-1)
