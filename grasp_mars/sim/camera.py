"""The fixed side-view depth camera: GIGA's viewpoint, r = 2l and theta = pi/3 from vertical,
looking at the workspace centre from the side opposite the arm's base.

Depth is linearised from PyBullet's z-buffer to metres along the optical axis. Intrinsics are
those of a pinhole with vertical field of view ``fov_deg`` (square pixels, principal point at
the image centre); extrinsics are ``T_world_cam`` in the OpenCV convention (x right, y down,
z forward).
"""

from __future__ import annotations

import numpy as np

from grasp_mars.constants import WORKSPACE_CENTER_WORLD_M
from grasp_mars.geometry import (  # the pybullet-free camera geometry (import it from there)
    CameraConfig,
    camera_eye_world_m,
    camera_intrinsics,
    camera_pose,
    depth_to_points_world,
)
from grasp_mars.sim.world import World


class Camera:
    def __init__(self, world: World, config: CameraConfig | None = None):
        self.world = world
        self.config = cfg = config or CameraConfig()
        cfg.validate()
        self.target_world_m = np.asarray(WORKSPACE_CENTER_WORLD_M)
        self.eye_world_m = camera_eye_world_m(cfg)
        p = world.p
        self._view = p.computeViewMatrix(
            self.eye_world_m.tolist(), self.target_world_m.tolist(), [0, 0, 1]
        )
        self._proj = p.computeProjectionMatrixFOV(
            cfg.fov_deg, cfg.width / cfg.height, cfg.near_m, cfg.far_m
        )

    @property
    def intrinsics(self) -> np.ndarray:
        """``K (3, 3)``, see :func:`camera_intrinsics`."""
        return camera_intrinsics(self.config)

    @property
    def T_world_cam(self) -> np.ndarray:
        """``(4, 4)`` camera pose in the world, see :func:`camera_pose`."""
        return camera_pose(self.config)

    def render_depth(self, filter_bodies: tuple[int, ...] = ()) -> np.ndarray:
        """``depth_m (H, W)`` float32, metres along the optical axis (far plane where empty).

        ``filter_bodies``: bodies whose pixels are removed (set to the far plane, as where
        nothing was hit), read from PyBullet's segmentation mask: the robot's self filter."""
        cfg = self.config
        p = self.world.p
        with self.world.timers("render"):
            _, _, _, zbuf, seg = p.getCameraImage(
                cfg.width,
                cfg.height,
                viewMatrix=self._view,
                projectionMatrix=self._proj,
                renderer=p.ER_TINY_RENDERER,
                flags=0 if filter_bodies else p.ER_NO_SEGMENTATION_MASK,
            )
            zbuf = np.asarray(zbuf, dtype=np.float64).reshape(cfg.height, cfg.width)
            depth = cfg.far_m * cfg.near_m / (cfg.far_m - (cfg.far_m - cfg.near_m) * zbuf)
            if filter_bodies:
                seg = np.asarray(seg).reshape(cfg.height, cfg.width)
                depth[np.isin(seg, filter_bodies)] = cfg.far_m
        return depth.astype(np.float32)

    def render_rgb(self, width: int, height: int) -> np.ndarray:
        """``(height, width, 3)`` uint8: a colour picture of the cell from this camera's
        viewpoint (for people: videos and the environment's ``render()``; no policy sees it)."""
        p = self.world.p
        proj = p.computeProjectionMatrixFOV(
            self.config.fov_deg, width / height, self.config.near_m, self.config.far_m
        )
        _, _, rgba, _, _ = p.getCameraImage(
            width,
            height,
            viewMatrix=self._view,
            projectionMatrix=proj,
            renderer=p.ER_TINY_RENDERER,
            flags=p.ER_NO_SEGMENTATION_MASK,
        )
        return np.asarray(rgba, dtype=np.uint8).reshape(height, width, 4)[..., :3].copy()

    def depth_to_points_world(self, depth_m: np.ndarray) -> np.ndarray:
        """Back-project a depth image to world points ``(H, W, 3)``."""
        return depth_to_points_world(depth_m, self.intrinsics, self.T_world_cam)
