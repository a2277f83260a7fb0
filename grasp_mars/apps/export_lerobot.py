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

Features (never the privileged object poses, ``privileged.objects``):

- ``observation.images.depth``: ``(H, W, 3)`` uint8, the depth in metres mapped linearly from
  ``DEPTH_IMAGE_RANGE_M`` to 0..255 (clipped; the empty background, 2 m, is 255) and repeated
  to 3 channels, as lerobot's ResNet backbones expect; the evaluator makes the same image
  (:mod:`grasp_mars.data.lerobot_format`, where both are defined).
- ``observation.state``: ``(4,)`` the hand position (world, m) and the gripper closure.
- ``action``: ``(4,)`` the normalised hand target and gripper command, as in the source
  dataset.

``--image=heightmap`` exports ``observation.images.heightmap`` instead: the top-down heightmap
reprojected from the fresh depth (48 x 48 cells over the 30 cm workspace, the grasp-map
critic's view), where an object's position in the image is its world xy, the frame the hand
targets live in (:func:`~grasp_mars.data.lerobot_format.heightmap_image`).

``--episodes=successes`` keeps only interactions that grasped (filtered BC, the usual way to
imitate a random policy's good episodes).

``--view=chunks`` writes instead what ``lerobot-train`` trains grasp_mars's own MARS and
interaction-level TD3-BC on, from an encoded dataset (grasp-mars-encode's): one frame per
chunk (``--segments=interaction`` or ``plan``) with the embedding, robot state and metric depth
of its observation and of the next one, the ``(16, 5)`` executed waypoints, ``action_is_pad``,
reward and done, one episode per round; ``--view=waypoints`` one frame per waypoint, for the
frame-level TD3-BC types (:mod:`grasp_mars.data.chunk_view`)::

    grasp-mars-export-lerobot --view=chunks --segments=plan \\
        --dataset.root=datasets/random_pile_encoded --output_dir=datasets/random_pile_chunks
"""

from __future__ import annotations

import json
import shutil
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
from tqdm import tqdm

from grasp_mars.constants import YAW_INDEX
from grasp_mars.data import chunk_view, lerobot_format, writer
from grasp_mars.data import features as F
from grasp_mars.data.chunks import SEGMENTS
from grasp_mars.data.lerobot_format import (
    DEPTH_IMAGE_RANGE_M,
    HEIGHTMAP_RANGE_M,
    IMAGE_STATE,
    IMAGES,
    export_features,
    image_state,
    observation_image,
)
from grasp_mars.data.loading import DatasetSpec, dataset_camera, read_columns, read_info
from grasp_mars.io import UserError, refuse_existing, versions, write_json

EPISODES = ("all", "successes")
VIEWS = ("interactions", *chunk_view.VIEWS)
EXPORT_FILE = lerobot_format.EXPORT_FILE


@dataclass
class ExportConfig:
    """Export a grasp_mars dataset as a LeRobot dataset lerobot-train trains on, the view
    lerobot's ACT and Diffusion Policy see (one episode per interaction, depth as an image) or
    the chunks grasp_mars's MARS and TD3-BC learn from (--view=chunks)."""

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
    view: str = "interactions"
    """interactions (lerobot's visual policies' view, above) | chunks (what lerobot-train
    trains grasp_mars's MARS and interaction-level TD3-BC types on, from an encoded dataset;
    one frame per chunk with s and s', the (16, 5) waypoints as action, action_is_pad, reward
    and done) | waypoints (the same per waypoint, for td3bc and dense_td3bc). episodes and
    image apply to the interactions view only."""
    segments: str = "interaction"
    """With --view=chunks, what one chunk is, interaction (what followed one observation) |
    plan (16 waypoints of the recording policy in a row); the policy's --policy.segments must
    match."""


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
    if cfg.view not in VIEWS:
        raise UserError(f"view must be one of {', '.join(VIEWS)}, got {cfg.view!r}")
    if cfg.view in chunk_view.VIEWS:
        return export_transitions(cfg)
    if cfg.episodes not in EPISODES:
        raise UserError(f"episodes must be one of {', '.join(EPISODES)}, got {cfg.episodes!r}")
    if cfg.image not in IMAGES:
        raise UserError(f"image must be one of {', '.join(IMAGES)}, got {cfg.image!r}")
    src = Path(cfg.dataset.root)
    try:
        info = read_info(src)
    except ValueError as e:
        raise UserError(str(e)) from None
    for key in (
        F.DEPTH,
        F.EE_POS,
        F.STATE,
        F.GRIPPER,
        F.ACTION,
        F.SUCCESS,
        F.FRESH,
        F.INTERACTION_INDEX,
    ):
        if key not in info["features"]:
            raise UserError(f"dataset {src} has no {key!r}: not a grasp-mars-generate dataset")
    out = Path(cfg.output_dir).expanduser().resolve()
    refuse_existing(out)
    if out.exists():  # an empty folder: LeRobotDataset.create makes it itself
        out.rmdir()
    repo_id = cfg.repo_id or f"grasp_mars/{out.name}"
    t0 = time.perf_counter()
    keys = [F.EE_POS, F.STATE, F.GRIPPER, F.ACTION, F.SUCCESS, F.FRESH, F.INTERACTION_INDEX]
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
    state = image_state(cols[F.EE_POS], cols[F.STATE][:, YAW_INDEX], cols[F.GRIPPER])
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
        "camera": asdict(dataset_camera(src)),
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


def export_transitions(cfg: ExportConfig) -> dict:
    """``--view=chunks|waypoints``: a transition view of an encoded dataset
    (:mod:`grasp_mars.data.chunk_view`)."""
    from grasp_mars.perception.encoded import dataset_encoder

    if cfg.segments not in SEGMENTS:
        raise UserError(f"segments must be one of {', '.join(SEGMENTS)}, got {cfg.segments!r}")
    src = Path(cfg.dataset.root)
    try:
        info = read_info(src)
    except ValueError as e:
        raise UserError(str(e)) from None
    missing = [k for k in chunk_view.COPIED if k not in info["features"]]
    if missing:
        raise UserError(
            f"dataset {src} has no {missing[0]!r}; the chunk view is made from an encoded "
            "dataset (grasp-mars-encode)"
        )
    encoder = dataset_encoder(src)
    out = Path(cfg.output_dir).expanduser().resolve()
    refuse_existing(out)
    t0 = time.perf_counter()
    try:
        if cfg.view == chunk_view.CHUNKS:
            frames, rounds, episodes = chunk_view.chunk_episodes(src, cfg.segments)
        else:
            frames, rounds, episodes = chunk_view.waypoint_episodes(src)
    except ValueError as e:
        raise UserError(f"dataset {src}: {e}") from None
    if out.exists():  # an empty folder: LeRobotDataset.create makes it itself
        out.rmdir()
    repo_id = cfg.repo_id or f"grasp_mars/{out.name}"
    feats = chunk_view.view_features(info["features"], cfg.view)
    episodes = tqdm(episodes, total=rounds, desc=f"export {cfg.view}")
    try:
        writer.write_episodes(out, repo_id, feats, episodes)
    except BaseException:
        shutil.rmtree(out, ignore_errors=True)  # (made here, a moment ago: nothing else in it)
        raise
    stats = {
        "source": str(src.resolve()),
        "encoder": str(encoder),
        "camera": asdict(dataset_camera(src)),
        "view": cfg.view,
        "segments": cfg.segments if cfg.view == chunk_view.CHUNKS else "waypoint",
        "episodes": rounds,
        "frames": frames,
        "wall_s": time.perf_counter() - t0,
    }
    record = {"config": _recorded(cfg), "stats": stats, "repo_id": repo_id, "versions": versions()}
    write_json(out / EXPORT_FILE, record)
    print(f"wrote {frames} {stats['segments']} transitions of {rounds} rounds of {src} to {out} "
          f"(repo id {repo_id})")  # fmt: skip
    return stats
