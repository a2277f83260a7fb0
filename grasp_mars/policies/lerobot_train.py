"""What ``lerobot-train`` hands a grasp_mars model, read the way ``grasp-mars-train`` reads the
dataset (:mod:`grasp_mars.training.mars`, :mod:`grasp_mars.training.td3bc`).

lerobot's ``make_policy`` builds a policy with the dataset's metadata and statistics
(``dataset_meta``, ``dataset_stats``) and then calls ``forward(batch)`` once per step. MARS and
the interaction-level TD3-BC types train on the chunk view of an encoded dataset, frame-level
TD3-BC (td3bc, dense_td3bc) on its waypoint view (:mod:`grasp_mars.data.chunk_view`,
``grasp-mars-export-lerobot --view=chunks|waypoints``): each frame holds s and s'.

A fresh model takes its normalisation from the view's own columns as grasp-mars-train computes
it from the dataset (:func:`view_statistics`), over every round (``grasp-mars-train`` holds the
last 10 % of rounds out), and MARS's state statistics over the chunks' observations (its trainer
takes every waypoint's frame).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch
from torch import Tensor

from grasp_mars.data import features as F
from grasp_mars.data.chunk_view import ACTION_IS_PAD, CHUNKS, WAYPOINTS, next_key
from grasp_mars.data.lerobot_format import EXPORT_FILE
from grasp_mars.io import read_json_dict


def view_record(dataset_meta) -> dict:
    """The export record of the dataset lerobot-train reads, ``{}`` for a dataset that is not a
    grasp-mars-export-lerobot view."""
    root = getattr(dataset_meta, "root", None)
    path = Path(root) / EXPORT_FILE if root is not None else None
    if path is None or not path.is_file():
        return {}
    return read_json_dict(path, "export record")


def check_training_data(config, dataset_meta) -> dict:
    """ValueError unless ``dataset_meta`` is the view ``config`` trains on under lerobot-train:
    the chunk view with the config's segments for interaction-level models, the waypoint view
    for frame-level ones. Returns the view's export stats (its source, encoder, segments)."""
    kind = config.type
    stats = view_record(dataset_meta).get("stats", {})
    view = CHUNKS if kind == "mars" or config.transition != "frame" else WAYPOINTS
    if stats.get("view") != view or next_key(F.ENV_STATE) not in dataset_meta.features:
        extra = " --segments=plan" if getattr(config, "segments", "") == "plan" else ""
        raise ValueError(
            f"lerobot-train trains --policy.type={kind} on the {view} view of an encoded "
            f"dataset: grasp-mars-export-lerobot --view={view}{extra} --dataset.root=ENCODED "
            f"--output_dir=VIEW (this is {stats.get('view') or 'not a grasp_mars view'})"
        )
    if getattr(config, "hold_return", False):
        raise ValueError(
            "--policy.hold_return sums rewards across a round's chunks, which a batch does not "
            "hold: train it with grasp-mars-train"
        )
    if view == WAYPOINTS:
        return stats
    if stats.get("segments") != config.segments:
        raise ValueError(
            f"the chunk view {dataset_meta.root} holds {stats.get('segments')} chunks, "
            f"--policy.segments is {config.segments}: export it with --segments={config.segments}"
        )
    if getattr(config, "encoder_states", "start") != "start":
        raise ValueError(
            "under lerobot-train MARS's encoder reads s_t only (--policy.encoder_states=start): "
            "the chunk view holds no state between two observations"
        )
    return stats


def view_statistics(dataset_meta, robot_state: bool, yaw: bool) -> dict[str, np.ndarray]:
    """The normalisation's inputs, as grasp-mars-train computes them, from the view's own
    columns (every round): ``state_mean``, ``state_std`` of the input state over the view's
    frames and, for the chunk view, the ``action`` ``(N, 16, 5)`` and ``executed`` ``(N, 16)``
    columns (for MARS's per-waypoint statistics over the executed waypoints,
    ``masked_action_stats``). lerobot's ``dataset_stats`` cannot give these: its statistics of a
    ``(16, 5)`` action are per channel, padding included. ValueError naming the column and the
    frame where a state, action or reward is not finite (lerobot-train checks none)."""
    from grasp_mars.data.chunks import input_states
    from grasp_mars.data.loading import read_columns, require_finite

    keys = [F.ENV_STATE, F.STATE]
    chunks = ACTION_IS_PAD in dataset_meta.features
    extra = [F.ACTION, F.REWARD, next_key(F.ENV_STATE), next_key(F.STATE)]
    cols = read_columns(dataset_meta.root, keys + extra + ([ACTION_IS_PAD] if chunks else []))
    require_finite(dataset_meta.root, {k: cols[k] for k in keys + extra})
    s = input_states(cols, robot_state, yaw).astype(np.float64)
    out = {"state_mean": s.mean(0), "state_std": s.std(0)}
    if chunks:
        out |= {
            "action": torch.as_tensor(cols[F.ACTION], dtype=torch.float64),
            "executed": ~torch.as_tensor(cols[ACTION_IS_PAD], dtype=torch.bool),
        }
    return out


def pair_states(batch: dict[str, Tensor], robot_state: bool, yaw: bool) -> tuple[Tensor, Tensor]:
    """Raw input states s and s' ``(B, input_dim)`` of a view's batch."""
    from grasp_mars.control.action_space import robot_state_of

    def state(env: str, robot: str) -> Tensor:
        if env not in batch or (robot_state and robot not in batch):
            raise ValueError(
                f"the batch has no {env!r}: lerobot-train trains grasp_mars models on a view "
                "(grasp-mars-export-lerobot --view=chunks|waypoints)"
            )
        s = batch[env]
        if s.dim() != 2:
            raise ValueError(f"{env} should be (B, {s.shape[-1]}), got {tuple(s.shape)}")
        return torch.cat([s, robot_state_of(batch[robot], yaw).to(s)], -1) if robot_state else s

    return (
        state(F.ENV_STATE, F.STATE),
        state(next_key(F.ENV_STATE), next_key(F.STATE)),
    )


def depth_pair(batch: dict[str, Tensor], height: int, width: int) -> tuple[Tensor, Tensor]:
    """The metric depth of s and of s' ``(B, height, width)`` (the view's rows are flat)."""
    out = []
    for key in (F.DEPTH, next_key(F.DEPTH)):
        d = batch[key]
        if d[0].numel() != height * width:
            raise ValueError(f"{key} has {d[0].numel()} values, the camera {height} x {width}")
        out.append(d.reshape(len(d), height, width))
    return out[0], out[1]


def done_of(batch: dict[str, Tensor]) -> Tensor:
    """``(B,)`` bool: no next observation in the round (``next.done``)."""
    return batch[F.DONE].reshape(len(batch[F.DONE]), -1)[:, 0].bool()


def executed_mask(batch: dict[str, Tensor]) -> Tensor:
    """``(B, 16)`` bool: the chunk's waypoints that ran."""
    return ~batch[ACTION_IS_PAD].bool()
