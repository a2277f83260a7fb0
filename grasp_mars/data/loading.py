"""Reading grasp_mars LeRobot datasets as whole numpy columns (fast, offline, read-only).

``LeRobotDataset`` is the reader for training loops that want items and chunks; the encoder and
the probes want every depth frame at once, which pyarrow gives without per-item overhead.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.compute as pc
import pyarrow.parquet as pq

from grasp_mars.constants import FIXED_WRIST_ACTION_DIM, HAND_DIM
from grasp_mars.data import features as F
from grasp_mars.io import read_json_dict

LEROBOT_DEFAULT_KEYS = ("timestamp", "frame_index", "episode_index", "index", "task_index")


def read_info(root: str | Path) -> dict:
    """``meta/info.json`` of a finalized LeRobot dataset, checked: ValueError naming the file
    when it is missing, not JSON or has no ``features``, or when the episode metadata that
    ``LeRobotDataset`` needs (``meta/episodes/*.parquet``) is missing or unreadable."""
    path = Path(root) / "meta" / "info.json"
    if not path.is_file():
        raise ValueError(f"{root} is not a finalized LeRobot dataset (no meta/info.json)")
    info = read_json_dict(path, "dataset info")
    if not isinstance(info.get("features"), dict) or not info["features"]:
        raise ValueError(f"{path} has no 'features': not a LeRobot dataset's info")
    action = info["features"].get(F.ACTION)
    shape = list(action.get("shape", [])) if isinstance(action, dict) else None
    if shape in ([HAND_DIM], [FIXED_WRIST_ACTION_DIM]):
        what = "gripper command and the yaw" if shape == [HAND_DIM] else "yaw"
        raise ValueError(
            f"dataset {root} was recorded before the {what} joined the action (its action is "
            f"{shape[0]} wide, now (x, y, z, yaw, gripper)); record it again with "
            "grasp-mars-generate"
        )
    if F.LEGACY_OBJECTS in info["features"]:
        raise ValueError(
            f"dataset {root} is of an older format (its privileged object poses are "
            f"{F.LEGACY_OBJECTS}, which lerobot's policies read as an input, now "
            f"{F.OBJECTS}, and it has no {F.DEPTH_VIEW}); record it again with grasp-mars-generate"
        )
    episodes = sorted((Path(root) / "meta" / "episodes").rglob("*.parquet"))
    if not episodes:
        raise ValueError(f"{root} has no episode metadata (meta/episodes/*.parquet)")
    for f in episodes:
        try:
            pq.read_metadata(f)
        except (pa.ArrowException, OSError) as e:
            raise ValueError(f"{f} cannot be read ({str(e).splitlines()[0][:100]})") from None
    return info


def dataset_camera(root: str | Path):
    """The camera a dataset was recorded with: the ``camera`` section of its
    ``generate_config.json`` (the default camera for a dataset that records none)."""
    from grasp_mars.geometry import CameraConfig, camera_from_dict

    path = Path(root) / "generate_config.json"
    if not path.is_file():
        return CameraConfig()
    config = read_json_dict(path, "generation config").get("config")
    return camera_from_dict(config.get("camera") if isinstance(config, dict) else None, path)


def require_feature(info: dict, key: str, root: str | Path) -> dict:
    if key not in info["features"]:
        raise ValueError(f"dataset {root} has no {key!r} feature")
    return info["features"][key]


def _to_numpy(column: pa.ChunkedArray, shape: tuple[int, ...], dtype: str) -> np.ndarray:
    arr = column.combine_chunks()
    while (
        pa.types.is_list(arr.type)
        or pa.types.is_fixed_size_list(arr.type)
        or isinstance(arr.type, pa.ExtensionType)
    ):
        arr = arr.storage if isinstance(arr.type, pa.ExtensionType) else arr.flatten()
    values = arr.to_numpy(zero_copy_only=False)
    n = len(column)
    return values.reshape((n, *shape) if shape != (1,) or values.size != n else (n, 1)).astype(
        np.dtype("bool" if dtype == "bool" else dtype), copy=False
    )


def read_columns(
    root: str | Path, keys: list[str], frames: np.ndarray | None = None
) -> dict[str, np.ndarray]:
    """Columns ``keys`` of every frame, in frame (``index``) order, shaped as the features say;
    with ``frames``, only those frames (global indices), in that order, read file by file so
    that a large column (the depth images) is never held whole."""
    root = Path(root)
    info = read_info(root)
    files = sorted((root / "data").rglob("*.parquet"))
    if not files:
        raise ValueError(f"dataset {root} has no data files")
    images = [k for k in keys if info["features"].get(k, {}).get("dtype") in ("image", "video")]
    if images:
        raise ValueError(
            f"{images[0]} is a camera image (PNG in the data files); read the exact depth "
            f"{F.DEPTH}, or the image through LeRobotDataset"
        )
    wanted = list(dict.fromkeys([*keys, "index"]))
    if frames is None:
        table = pa.concat_tables([pq.read_table(f, columns=wanted) for f in files])
        order = np.argsort(table.column("index").to_numpy())
    else:
        frames = np.asarray(frames, dtype=np.int64).reshape(-1)
        keep = pa.array(np.unique(frames))
        parts = []
        for f in files:
            t = pq.read_table(f, columns=wanted)
            parts.append(t.filter(pc.is_in(t.column("index"), value_set=keep)))
        table = pa.concat_tables(parts)
        index = table.column("index").to_numpy()
        pos = {int(i): k for k, i in enumerate(index)}
        missing = [int(f) for f in frames if int(f) not in pos]
        if missing:
            raise ValueError(f"dataset {root} has no frame {missing[0]}")
        order = np.array([pos[int(f)] for f in frames], dtype=np.int64)
    out = {}
    for key in keys:
        if key in LEROBOT_DEFAULT_KEYS:
            out[key] = table.column(key).to_numpy()[order]
            continue
        feat = require_feature(info, key, root)
        out[key] = _to_numpy(table.column(key), tuple(feat["shape"]), feat["dtype"])[order]
    return out


def require_finite(root: str | Path, columns: dict[str, np.ndarray]) -> None:
    """ValueError naming the first column (and frame) of ``columns`` with NaN or infinity:
    a model trained on them would be non-finite too."""
    for key, values in columns.items():
        v = np.asarray(values)
        if v.dtype.kind == "f" and not np.all(np.isfinite(v)):
            frame = int(np.argwhere(~np.isfinite(v.reshape(len(v), -1)))[0, 0])
            raise ValueError(f"dataset {root}: {key} has NaN or infinite values (frame {frame})")


@dataclass
class DatasetSpec:
    """A local LeRobot dataset."""

    root: str | None = None
    """Dataset folder (required)."""
