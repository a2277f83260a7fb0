"""A view of a grasp_mars dataset that lerobot's own visual policies train on
(``grasp-mars-export-lerobot``): ACT and Diffusion Policy, trained by ``lerobot-train``.

    grasp-mars-export-lerobot --dataset.root=datasets/random_pile \\
        --output_dir=datasets/random_pile_lerobot [--episodes=successes]

One episode per interaction, as the policy meets it under intermittent control: every frame
of interaction ``j`` carries the depth image of ``j``'s fresh observation (the only view the
policy has until the next one), the frame's own hand position and gripper closure, and the
waypoint's hand target as ``action``. A chunk of 16 actions from the first frame is exactly
the sequence the recording policy emitted from that observation; chunks from later frames
stop at the interaction's end (lerobot pads them), never reaching into the next sequence.

Features (never the privileged ``observation.environment_state``):

- ``observation.images.depth``: ``(H, W, 3)`` uint8, the depth in metres mapped linearly from
  :data:`DEPTH_IMAGE_RANGE_M` to 0..255 (clipped; the empty background, 2 m, is 255) and
  repeated to 3 channels, as lerobot's ResNet backbones expect; the evaluator makes the same
  image (:func:`depth_image`).
- ``observation.state``: ``(4,)`` the hand position (world, m) and the gripper closure.
- ``action``: ``(3,)`` the normalised hand target, as in the source dataset.

``--image=heightmap`` exports ``observation.images.heightmap`` instead: the top-down heightmap
reprojected from the fresh depth (48 x 48 cells over the 30 cm workspace, the grasp-map
critic's view), where an object's position in the image is its world xy, the frame the hand
targets live in (:func:`heightmap_image`).

``--episodes=successes`` keeps only interactions that grasped (filtered BC, the usual way to
imitate a random policy's good episodes).
"""

from __future__ import annotations

import functools
import json
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from tqdm import tqdm

from grasp_mars.data import features as F
from grasp_mars.data import writer
from grasp_mars.data.loading import DatasetSpec, read_columns, read_info
from grasp_mars.io import UserError, refuse_existing, versions, write_json

DEPTH_IMAGE = "observation.images.depth"
HEIGHTMAP_IMAGE = "observation.images.heightmap"
IMAGE_STATE = "observation.state"
DEPTH_IMAGE_RANGE_M = (0.4, 1.4)
"""Depth mapped to 0..255 (about 4 mm a step): the table and the objects of the side view lie
between 0.49 and 1.2 m; farther (the empty background) is 255."""
HEIGHTMAP_RANGE_M = 0.15
"""Heights above the table mapped to 0..255 (about 0.6 mm a step; the objects are under
12 cm)."""
IMAGES = {"depth": DEPTH_IMAGE, "heightmap": HEIGHTMAP_IMAGE}
"""``--image`` -> the exported image feature."""
EPISODES = ("all", "successes")
EXPORT_FILE = "grasp_mars_export.json"
"""Written next to ``meta/``: the source dataset and the settings of the export."""


def depth_image(depth_m: np.ndarray) -> np.ndarray:
    """``(H, W)`` depth in metres -> ``(H, W, 3)`` uint8, the exported image."""
    lo, hi = DEPTH_IMAGE_RANGE_M
    scaled = np.clip((np.asarray(depth_m, dtype=np.float32) - lo) / (hi - lo), 0.0, 1.0)
    gray = np.round(scaled * 255.0).astype(np.uint8)
    return np.repeat(gray[..., None], 3, axis=-1)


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
        IMAGE_STATE: {"dtype": "float32", "shape": (4,), "names": ["x", "y", "z", "gripper"]},
        F.ACTION: {"dtype": "float32", "shape": (3,), "names": ["x", "y", "z"]},
    }


@dataclass
class ExportConfig:
    """Export a grasp_mars dataset as a LeRobot dataset lerobot's ACT and Diffusion Policy
    train on (one episode per interaction, depth as an image)."""

    dataset: DatasetSpec = field(default_factory=DatasetSpec)
    output_dir: str | None = None
    """The new dataset's folder (required; must not exist)."""
    repo_id: str | None = None
    """Its LeRobot repo id (default grasp_mars/DIRNAME), what lerobot-train's --dataset.repo_id
    must name."""
    episodes: str = "all"
    """all (every recorded interaction) | successes (only interactions that grasped)."""
    image: str = "depth"
    """depth (observation.images.depth, the side view's depth as 64 x 64 x 3) | heightmap
    (observation.images.heightmap, the top-down heightmap reprojected from it, 48 x 48 cells
    over the workspace, the grasp-map critic's view, where an object's image position is its
    world xy)."""


def interactions(columns: dict[str, np.ndarray]) -> list[np.ndarray]:
    """Frame positions of each interaction, in dataset order (episode, then interaction)."""
    key = columns["episode_index"].astype(np.int64) * 10_000 + columns[F.INTERACTION_INDEX].reshape(
        -1
    ).astype(np.int64)
    starts = np.flatnonzero(np.r_[True, key[1:] != key[:-1]])
    return np.split(np.arange(len(key)), starts[1:])


def _recorded(cfg: ExportConfig) -> dict:
    """``cfg`` as the command's flags record it (what the report quotes)."""
    import draccus

    return json.loads(json.dumps(draccus.encode(cfg), default=str))


def export(cfg: ExportConfig) -> dict:
    if not cfg.dataset.root:
        raise UserError("--dataset.root is required (a grasp-mars-generate dataset)")
    if not cfg.output_dir:
        raise UserError("--output_dir is required (e.g. --output_dir=datasets/NAME_lerobot)")
    if cfg.episodes not in EPISODES:
        raise UserError(f"episodes must be one of {', '.join(EPISODES)}, got {cfg.episodes!r}")
    if cfg.image not in IMAGES:
        raise UserError(f"image must be one of {', '.join(IMAGES)}, got {cfg.image!r}")
    src = Path(cfg.dataset.root)
    try:
        info = read_info(src)
    except ValueError as e:
        raise UserError(str(e)) from None
    for key in (F.DEPTH, F.EE_POS, F.GRIPPER, F.ACTION, F.SUCCESS, F.FRESH, F.INTERACTION_INDEX):
        if key not in info["features"]:
            raise UserError(f"dataset {src} has no {key!r}: not a grasp-mars-generate dataset")
    out = Path(cfg.output_dir).expanduser().resolve()
    refuse_existing(out)
    if out.exists():  # an empty folder: LeRobotDataset.create makes it itself
        out.rmdir()
    repo_id = cfg.repo_id or f"grasp_mars/{out.name}"
    t0 = time.perf_counter()
    keys = [F.EE_POS, F.GRIPPER, F.ACTION, F.SUCCESS, F.FRESH, F.INTERACTION_INDEX]
    cols = read_columns(src, [*keys, "episode_index"])
    groups = interactions(cols)
    if cfg.episodes == "successes":
        groups = [g for g in groups if cols[F.SUCCESS][g].any()]
    if not groups:
        raise UserError(f"dataset {src} has no interaction that grasped; nothing to export")
    stale = [int(g[0]) for g in groups if not cols[F.FRESH][g[0]].all()]
    if stale:
        raise UserError(f"dataset {src}: interaction at frame {stale[0]} has no fresh first frame")
    first = np.array([g[0] for g in groups])
    depth = read_columns(src, [F.DEPTH], frames=first)[F.DEPTH]
    state = np.concatenate([cols[F.EE_POS], cols[F.GRIPPER]], axis=1).astype(np.float32)
    key = IMAGES[cfg.image]
    first_image = observation_image(cfg.image, depth[0])
    feats = export_features(*first_image.shape[:2], image=cfg.image)

    def episodes():
        for g, d in zip(groups, depth, strict=True):
            image = observation_image(cfg.image, d)
            yield [{key: image, IMAGE_STATE: state[i], F.ACTION: cols[F.ACTION][i]} for i in g]

    writer.write_episodes(out, repo_id, feats, tqdm(episodes(), total=len(groups), desc="export"))
    stats = {
        "source": str(src),
        "episodes": len(groups),
        "frames": int(sum(len(g) for g in groups)),
        "selection": cfg.episodes,
        "image": cfg.image,
        "depth_image_range_m": list(DEPTH_IMAGE_RANGE_M),
        "heightmap_range_m": HEIGHTMAP_RANGE_M,
        "wall_s": time.perf_counter() - t0,
    }
    record = {"config": _recorded(cfg), "stats": stats, "repo_id": repo_id, "versions": versions()}
    write_json(out / EXPORT_FILE, record)
    print(
        f"wrote {stats['episodes']} interaction episodes ({stats['frames']} frames, "
        f"{cfg.episodes}) of {src} to {out} (repo id {repo_id})"
    )
    return stats
