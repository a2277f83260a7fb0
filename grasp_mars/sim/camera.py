"""The fixed side-view depth camera: GIGA's viewpoint, r = 2l and theta = pi/3 from vertical,
looking at the workspace centre from the side opposite the arm's base.

Depth is linearised from PyBullet's z-buffer to metres along the optical axis. Intrinsics are
those of a pinhole with vertical field of view ``fov_deg`` (square pixels, principal point at
the image centre); extrinsics are ``T_world_cam`` in the OpenCV convention (x right, y down,
z forward).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from grasp_mars.constants import (
    CAMERA_FAR_M,
    CAMERA_FOV_DEG,
    CAMERA_NEAR_M,
    CAMERA_POLAR_RAD,
    CAMERA_RADIUS_M,
    DEPTH_RESOLUTION,
    WORKSPACE_CENTER_WORLD_M,
)
from grasp_mars.geometry import depth_to_points_world
from grasp_mars.sim.world import World


@dataclass
class CameraConfig:
    """Side-view depth camera."""

    width: int = DEPTH_RESOLUTION
    """Image width in pixels."""
    height: int = DEPTH_RESOLUTION
    """Image height in pixels."""
    fov_deg: float = CAMERA_FOV_DEG
    """Vertical field of view; 45 deg frames the whole 30 cm cube from r = 0.6 m."""
    radius_m: float = CAMERA_RADIUS_M
    """Distance from the workspace centre (r = 2l)."""
    polar_rad: float = CAMERA_POLAR_RAD
    """Angle from the vertical (theta = pi/3)."""
    near_m: float = CAMERA_NEAR_M
    """Near clipping plane in metres."""
    far_m: float = CAMERA_FAR_M
    """Far clipping plane in metres; empty pixels read this depth."""

    def validate(self) -> None:
        """Refuse a camera that cannot render (one-line ValueError naming the flag): PyBullet
        returns no image for a non-positive size (a cryptic reshape error later), and a field
        of view outside (0, 180) deg, clipping planes out of order or a camera on the vertical
        through the workspace centre (whose view has no defined "right") give NaN intrinsics,
        depth or pose."""
        for name in ("width", "height"):
            value = getattr(self, name)
            if value < 1:
                raise ValueError(f"camera.{name} must be >= 1 pixel, got {value}")
        if not (math.isfinite(self.fov_deg) and 0.0 < self.fov_deg < 180.0):
            raise ValueError(f"camera.fov_deg must be in (0, 180) degrees, got {self.fov_deg}")
        if not (math.isfinite(self.radius_m) and self.radius_m > 0.0):
            raise ValueError(f"camera.radius_m must be > 0, got {self.radius_m}")
        if not (math.isfinite(self.polar_rad) and 0.0 < self.polar_rad < math.pi):
            raise ValueError(f"camera.polar_rad must be in (0, pi), got {self.polar_rad}")
        if not (math.isfinite(self.near_m) and self.near_m > 0.0):
            raise ValueError(f"camera.near_m must be > 0, got {self.near_m}")
        if not (math.isfinite(self.far_m) and self.far_m > self.near_m):
            raise ValueError(
                f"camera.far_m must be > camera.near_m ({self.near_m}), got {self.far_m}"
            )


def camera_eye_world_m(cfg: CameraConfig) -> np.ndarray:
    """The camera's position: on the +x side of the workspace centre, opposite the base."""
    return np.asarray(WORKSPACE_CENTER_WORLD_M) + cfg.radius_m * np.array(
        [np.sin(cfg.polar_rad), 0.0, np.cos(cfg.polar_rad)]
    )


def camera_intrinsics(cfg: CameraConfig) -> np.ndarray:
    """``K (3, 3)``: fx = fy = (H / 2) / tan(fov / 2), principal point at the centre.

    Pixel centres are at +0.5; TinyRenderer's rows sit half a pixel lower than that
    convention (measured: with cy = H/2 - 0.5 the table plane's depth matches ray casting
    to 2e-6 m), hence the -0.5 on cy."""
    f = 0.5 * cfg.height / np.tan(np.deg2rad(cfg.fov_deg) / 2.0)
    return np.array([[f, 0.0, cfg.width / 2.0], [0.0, f, cfg.height / 2.0 - 0.5], [0.0, 0.0, 1.0]])


def camera_pose(cfg: CameraConfig) -> np.ndarray:
    """``T_world_cam (4, 4)``: the camera pose in the world, OpenCV axes (z forward, y down)."""
    eye = camera_eye_world_m(cfg)
    z = np.asarray(WORKSPACE_CENTER_WORLD_M) - eye
    z /= np.linalg.norm(z)
    x = np.cross(z, [0.0, 0.0, 1.0])
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    t = np.eye(4)
    t[:3, :3] = np.stack([x, y, z], axis=1)
    t[:3, 3] = eye
    return t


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

    def render_depth(self) -> np.ndarray:
        """``depth_m (H, W)`` float32, metres along the optical axis (far plane where empty)."""
        cfg = self.config
        with self.world.timers("render"):
            _, _, _, zbuf, _ = self.world.p.getCameraImage(
                cfg.width,
                cfg.height,
                viewMatrix=self._view,
                projectionMatrix=self._proj,
                renderer=self.world.p.ER_TINY_RENDERER,
                flags=self.world.p.ER_NO_SEGMENTATION_MASK,
            )
            zbuf = np.asarray(zbuf, dtype=np.float64).reshape(cfg.height, cfg.width)
            depth = cfg.far_m * cfg.near_m / (cfg.far_m - (cfg.far_m - cfg.near_m) * zbuf)
        return depth.astype(np.float32)

    def depth_to_points_world(self, depth_m: np.ndarray) -> np.ndarray:
        """Back-project a depth image to world points ``(H, W, 3)``."""
        return depth_to_points_world(depth_m, self.intrinsics, self.T_world_cam)
