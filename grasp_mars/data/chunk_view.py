"""The transition views of an encoded grasp_mars dataset: the LeRobot datasets ``lerobot-train``
trains grasp_mars's own models on (``grasp-mars-export-lerobot --view=chunks|waypoints``).

``chunks`` (MARS and the interaction-level TD3-BC types): one frame per chunk (an interaction,
or a plan of the recording policy with ``--segments=plan``, :mod:`grasp_mars.data.chunks`);
``waypoints`` (frame-level TD3-BC, td3bc and dense_td3bc): one frame per executed waypoint. One
episode per round, in recorded order. Each frame is one transition:

- ``observation.environment_state``, ``observation.state``, ``observation.depth``: its
  observation s (the embedding, the robot's own state, the metric depth the grasp-map critic's
  heightmap is made from, flattened to ``(H * W,)``), copied from the source;
- ``observation.next.environment_state``, ``observation.next.state``, ``observation.next.depth``:
  the next observation s' (the next chunk's, or the next waypoint's), s itself after the round's
  last one (``next.done``);
- ``action``: chunks ``(16, 5)``, the executed waypoints at their indices, zeros where none
  ran, and ``action_is_pad`` ``(16,)``, True there (lerobot's name for padded steps, so that its
  processors pass it to the policy); waypoints ``(5,)``, the waypoint's action;
- ``next.reward`` (a chunk's summed reward), ``next.done`` (no next observation in the round),
  ``next.success`` (a grasp succeeded).

s' is stored in the frame rather than asked for with ``observation_delta_indices = [0, 1]``,
and the depth flat: lerobot's loader takes 3.1 ms a sample of this view on 2 cores, 5.2 times
as long through delta indices and 1.17 times with the depth as ``(64, 64)`` (``make bench``,
section view, 2026-12-24), and a training run draws hundreds of thousands.
"""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import numpy as np

from grasp_mars.constants import ACTION_DIM, HORIZON
from grasp_mars.data import features as F
from grasp_mars.data.chunks import load_chunks
from grasp_mars.data.loading import read_columns

CHUNKS = "chunks"
WAYPOINTS = "waypoints"
VIEWS = (CHUNKS, WAYPOINTS)
"""The views' names in ``grasp_mars_export.json`` (``stats.view``)."""
ACTION_IS_PAD = "action_is_pad"
"""Chunks: ``(16,)`` bool, the chunk's waypoints that never ran."""
COPIED = (F.ENV_STATE, F.STATE, F.DEPTH)
"""The observation features copied from the source dataset, at s and at s'."""


def next_key(key: str) -> str:
    """The view's key of s' for observation key ``key`` (``observation.next.*``)."""
    return "observation.next." + key.removeprefix("observation.")


def view_features(source_features: dict, view: str) -> dict[str, dict]:
    """The view's LeRobot features (the copied ones as the source declares them)."""
    feats: dict[str, dict] = {}
    for k in COPIED:
        spec = dict(source_features[k]) | {"shape": tuple(source_features[k]["shape"])}
        if k == F.DEPTH:  # flat: lerobot reads a (4096,) row in half the time of a (64, 64)
            spec |= {"shape": (int(np.prod(spec["shape"])),), "names": None}
        feats[k] = spec
        feats[next_key(k)] = dict(spec)
    if view == CHUNKS:
        feats[F.ACTION] = {
            "dtype": "float32",
            "shape": (HORIZON, ACTION_DIM),
            "names": ["waypoint", "channel"],
        }
        feats[ACTION_IS_PAD] = {"dtype": "bool", "shape": (HORIZON,), "names": None}
    else:
        feats[F.ACTION] = {"dtype": "float32", "shape": (ACTION_DIM,), "names": F.ACTION_NAMES}
    return feats | {
        F.REWARD: {"dtype": "float32", "shape": (1,), "names": None},
        F.DONE: {"dtype": "bool", "shape": (1,), "names": None},
        F.SUCCESS: {"dtype": "bool", "shape": (1,), "names": None},
    }


def _observations(cols: dict, depth: np.ndarray, s: int, s2: int, ds: int, ds2: int) -> dict:
    """The copied observation features of frame ``s`` and, as s', of frame ``s2`` (``ds``,
    ``ds2``: their rows of ``depth``)."""
    out = {}
    for key, frame in ((F.ENV_STATE, s), (F.STATE, s)):
        out[key] = cols[key][frame].astype(np.float32)
        out[next_key(key)] = cols[key][s2].astype(np.float32)
    out[F.DEPTH] = depth[ds].astype(np.float32).reshape(-1)
    out[next_key(F.DEPTH)] = depth[ds2].astype(np.float32).reshape(-1)
    return out


def chunk_episodes(root: str | Path, segments: str) -> tuple[int, int, Iterator[list[dict]]]:
    """Frames and rounds of encoded dataset ``root``'s chunk view, and an iterator of its frames,
    one list per round (what :func:`grasp_mars.data.writer.write_episodes` takes)."""
    chunks, cols = load_chunks(root, (F.ENV_STATE, F.STATE), segments)
    waypoints = chunks.waypoints(ACTION_DIM).astype(np.float32)
    nxt = np.where(chunks.next_start >= 0, chunks.next_start, chunks.start)
    frames = np.unique(np.concatenate([chunks.start, nxt]))
    depth = read_columns(root, [F.DEPTH], frames=frames)[F.DEPTH]  # ~16 KB a chunk
    row = {int(f): i for i, f in enumerate(frames)}
    rounds = np.split(np.arange(len(chunks)), np.flatnonzero(np.diff(chunks.episode)) + 1)

    def episodes():
        for idx in rounds:
            yield [
                _observations(cols, depth, s, s2, row[int(s)], row[int(s2)])
                | {
                    F.ACTION: waypoints[i],
                    ACTION_IS_PAD: ~chunks.mask[i],
                    F.REWARD: np.array([chunks.reward[i]], np.float32),
                    F.DONE: np.array([chunks.done[i]]),
                    F.SUCCESS: np.array([chunks.success[i]]),
                }
                for i, s, s2 in zip(idx, chunks.start[idx], nxt[idx], strict=True)
            ]

    return len(chunks), len(rounds), episodes()


def waypoint_episodes(root: str | Path) -> tuple[int, int, Iterator[list[dict]]]:
    """As :func:`chunk_episodes`, one frame per executed waypoint (s' the next frame of the
    round, the frame itself at the round's end, where done is True)."""
    keys = [F.ENV_STATE, F.STATE, F.ACTION, F.REWARD, F.DONE, F.SUCCESS, "episode_index"]
    cols = read_columns(root, keys)
    ep = cols["episode_index"].reshape(-1)
    n = len(ep)
    if n == 0:
        raise ValueError("dataset has no frames")
    last = np.ones(n, bool)
    last[:-1] = ep[1:] != ep[:-1]
    done = last | cols[F.DONE].reshape(-1).astype(bool)
    nxt = np.where(last, np.arange(n), np.arange(n) + 1)
    rounds = np.split(np.arange(n), np.flatnonzero(last[:-1]) + 1)

    def episodes():
        for idx in rounds:  # one round's depth at a time (every frame has one)
            frames = np.unique(np.concatenate([idx, nxt[idx]]))
            depth = read_columns(root, [F.DEPTH], frames=frames)[F.DEPTH]
            row = {int(f): i for i, f in enumerate(frames)}
            yield [
                _observations(cols, depth, i, nxt[i], row[int(i)], row[int(nxt[i])])
                | {
                    F.ACTION: cols[F.ACTION][i].astype(np.float32),
                    F.REWARD: cols[F.REWARD][i].reshape(1).astype(np.float32),
                    F.DONE: np.array([done[i]]),
                    F.SUCCESS: cols[F.SUCCESS][i].reshape(1).astype(bool),
                }
                for i in idx
            ]

    return n, len(rounds), episodes()
