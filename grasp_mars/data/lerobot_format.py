"""The features of grasp_mars's dataset as lerobot's own visual policies see it: what
``grasp-mars-export-lerobot`` writes and what the evaluator gives a lerobot-trained policy at
each fresh observation (:mod:`grasp_mars.policies.lerobot_chunk`). One definition, so training
and acting see the same image.
"""

from __future__ import annotations

import functools

import numpy as np

from grasp_mars.constants import ACTION_DIM
from grasp_mars.data import features as F

IMAGE_STATE_NAMES = ["x", "y", "z", "yaw", "gripper"]
"""The exported robot state: the hand (world, m), its yaw (rad) and the gripper's closure."""

DEPTH_IMAGE = F.DEPTH_VIEW
"""The depth camera image, as the recorded datasets and the export carry it."""
HEIGHTMAP_IMAGE = "observation.images.heightmap"
DEPTH_BYTES_IMAGE = "observation.images.depth_m"
"""The metric depth as an image lerobot's evaluator carries unchanged (:func:`depth_to_bytes`;
the ``grasp_cell`` environment's sequence mode)."""
IMAGE_STATE = "observation.state"
DEPTH_IMAGE_RANGE_M = (0.4, 1.4)
"""Depth mapped to 0..255 (about 4 mm a step): the table and the objects of the side view lie
between 0.49 and 1.2 m; farther (the empty background) is 255."""
HEIGHTMAP_RANGE_M = 0.15
"""Heights above the table mapped to 0..255 (about 0.6 mm a step; the objects are under
12 cm)."""
IMAGES = {"depth": DEPTH_IMAGE, "heightmap": HEIGHTMAP_IMAGE}
EXPORT_FILE = "grasp_mars_export.json"
"""Written next to an export's ``meta/`` (grasp-mars-export-lerobot): the source dataset, the
settings and the camera of the export."""
"""``--image`` -> the exported image feature."""


def depth_image(depth_m: np.ndarray) -> np.ndarray:
    """``(H, W)`` depth in metres -> ``(H, W, 3)`` uint8, the exported image."""
    lo, hi = DEPTH_IMAGE_RANGE_M
    scaled = np.clip((np.asarray(depth_m, dtype=np.float32) - lo) / (hi - lo), 0.0, 1.0)
    gray = np.round(scaled * 255.0).astype(np.uint8)
    return np.repeat(gray[..., None], 3, axis=-1)


def depth_to_bytes(depth_m: np.ndarray) -> np.ndarray:
    """``(H, W)`` float32 metres -> ``(H, W, 4)`` uint8, each value's four bytes (little-endian):
    an image lerobot's evaluator carries unchanged; :func:`bytes_to_depth` undoes it exactly."""
    d = np.ascontiguousarray(np.asarray(depth_m, dtype="<f4"))
    return d.view(np.uint8).reshape(*d.shape, 4)


def bytes_to_depth(image) -> np.ndarray:
    """The inverse of :func:`depth_to_bytes`, also of its image as lerobot hands it to a policy:
    ``(..., 4, H, W)`` floats in ``[0, 1]`` (bytes / 255, channel-first) -> ``(..., H, W)``
    float32."""
    a = np.asarray(image)
    if a.dtype != np.uint8:
        a = np.rint(np.moveaxis(a, -3, -1) * 255.0).astype(np.uint8)
    return np.ascontiguousarray(a).view("<f4")[..., 0].astype(np.float32)


def heightmap_image(depth_m: np.ndarray) -> np.ndarray:
    """``(H, W)`` depth in metres -> ``(C, C, 3)`` uint8: the top-down heightmap reprojected
    from it (:class:`~grasp_mars.perception.heightmap.Heightmap`, the grasp-map critic's
    input), height above the table 0..HEIGHTMAP_RANGE_M as 0..255 in channels 0 and 1, the
    seen mask (0 | 255) in channel 2. Row ``i`` is world x, column ``j`` world y."""
    d = np.asarray(depth_m, dtype=np.float32)
    hm = _heightmap(*d.shape)(d[None])[0].numpy()  # (2, C, C)
    height = np.round(np.clip(hm[0] / HEIGHTMAP_RANGE_M, 0.0, 1.0) * 255.0).astype(np.uint8)
    seen = (hm[1] > 0.5).astype(np.uint8) * 255
    return np.stack([height, height, seen], axis=-1)


@functools.cache
def _heightmap(height: int, width: int):
    """The reprojection of a ``height x width`` depth image (built once per shape)."""
    from grasp_mars.geometry import CameraConfig
    from grasp_mars.perception.heightmap import Heightmap

    return Heightmap(CameraConfig(height=height, width=width))


def observation_image(kind: str, depth_m: np.ndarray) -> np.ndarray:
    """The exported image of ``kind`` (a key of :data:`IMAGES`) from one depth image."""
    return depth_image(depth_m) if kind == "depth" else heightmap_image(depth_m)


def export_features(height: int, width: int, image: str = "depth") -> dict[str, dict]:
    return {
        IMAGES[image]: {
            "dtype": "image",
            "shape": (height, width, 3),
            "names": ["height", "width", "channels"],
        },
        IMAGE_STATE: {"dtype": "float32", "shape": (5,), "names": IMAGE_STATE_NAMES},
        F.ACTION: {"dtype": "float32", "shape": (ACTION_DIM,), "names": F.ACTION_NAMES},
    }


def image_state(tcp_world_m: np.ndarray, yaw_rad: np.ndarray, closure: np.ndarray) -> np.ndarray:
    """``(..., 5)`` float32 exported states (``IMAGE_STATE_NAMES``) from the hand ``(..., 3)``,
    its yaw ``(...)`` and the gripper's closure ``(...)`` or ``(..., 1)``."""
    tcp = np.asarray(tcp_world_m, dtype=np.float32)
    yaw = np.asarray(yaw_rad, dtype=np.float32).reshape(tcp.shape[:-1] + (1,))
    closure = np.asarray(closure, dtype=np.float32).reshape(tcp.shape[:-1] + (1,))
    return np.concatenate([tcp, yaw, closure], axis=-1)
