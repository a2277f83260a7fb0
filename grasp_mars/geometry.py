"""Pure-numpy camera geometry shared by the simulator and the policies (no PyBullet)."""

from __future__ import annotations

import numpy as np


def pixel_rays_world(k: np.ndarray, t_world_cam: np.ndarray, height: int, width: int) -> np.ndarray:
    """Per-pixel ray directions ``(H, W, 3)`` in the world frame, scaled so that the point at
    depth d (metres along the optical axis) is ``eye + d * ray``. ``k (3, 3)`` intrinsics,
    ``t_world_cam (4, 4)`` OpenCV-convention extrinsics; pixel centres at +0.5."""
    u, v = np.meshgrid(np.arange(width) + 0.5, np.arange(height) + 0.5)
    rays_cam = np.stack([(u - k[0, 2]) / k[0, 0], (v - k[1, 2]) / k[1, 1], np.ones_like(u)], -1)
    return rays_cam @ t_world_cam[:3, :3].T


def depth_to_points_world(
    depth_m: np.ndarray, k: np.ndarray, t_world_cam: np.ndarray
) -> np.ndarray:
    """Back-project a depth image ``(H, W)`` to world points ``(H, W, 3)``."""
    rays = pixel_rays_world(k, t_world_cam, *depth_m.shape)
    return t_world_cam[:3, 3] + depth_m[..., None].astype(np.float64) * rays
