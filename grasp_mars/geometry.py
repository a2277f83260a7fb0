"""Pure-numpy geometry shared by the simulator and the policies (no PyBullet): the side-view
camera's configuration, intrinsics and pose, back-projection of depth images, the workspace's
extent (what the cell counts as still on the table) and the hand's yaw."""

from __future__ import annotations

import dataclasses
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
    TABLE_TOP_Z_M,
    WORKSPACE_CENTER_WORLD_M,
    WORKSPACE_ORIGIN_WORLD_M,
    WORKSPACE_SIZE_M,
)


def hand_yaw(r_world_link6: np.ndarray) -> np.ndarray:
    """The yaw about world z of link6 rotation(s) ``(..., 3, 3)``: the angle of its x axis, so
    for a top-down hand ``Rz(psi) @ diag(1, -1, -1)`` it is ``psi`` (radians, in ``(-pi, pi]``).
    The fingers then close along world y turned by ``psi``."""
    r = np.asarray(r_world_link6, dtype=np.float64)
    return np.arctan2(r[..., 1, 0], r[..., 0, 0])


def in_workspace(position_world_m: np.ndarray) -> bool:
    """Whether a point (an object's position) lies in the workspace: inside its 30 cm square
    in xy, between 2 cm below the table and its top in z. Objects outside it are in the box or
    lost (``Scene.remove_outside``)."""
    pos = np.asarray(position_world_m)
    lo = np.asarray(WORKSPACE_ORIGIN_WORLD_M)
    inside_xy = np.all(pos[:2] >= lo[:2]) and np.all(pos[:2] <= lo[:2] + WORKSPACE_SIZE_M)
    return bool(inside_xy and TABLE_TOP_Z_M - 0.02 <= pos[2] <= WORKSPACE_SIZE_M)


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


def camera_from_dict(d: dict | None, where: object) -> CameraConfig:
    """A recorded camera section as a CameraConfig (None: the default camera); ValueError
    naming ``where`` for unknown fields or an invalid camera."""
    from dataclasses import fields

    if d is None:
        return CameraConfig()
    names = {f.name for f in fields(CameraConfig)}
    if not isinstance(d, dict) or set(d) - names:
        raise ValueError(f"{where}: camera {d!r} is not a camera config ({sorted(names)})")
    cam = CameraConfig(**d)
    cam.validate()
    return cam


def check_camera(camera: CameraConfig, trained: CameraConfig) -> None:
    """ValueError naming the fields where ``camera`` differs from the one a policy's training
    images came from (``trained``)."""
    diff = [
        f"{f.name} {getattr(camera, f.name)} (trained with {getattr(trained, f.name)})"
        for f in dataclasses.fields(CameraConfig)
        if getattr(camera, f.name) != getattr(trained, f.name)
    ]
    if diff:
        raise ValueError(
            "the camera differs from the one this policy was trained with: "
            + ", ".join(diff)
            + "; evaluate with its camera (--camera.*) or train on data from this one"
        )
