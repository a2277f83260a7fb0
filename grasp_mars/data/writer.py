"""The one dataset writer: round shards, crash-safe, merged with lerobot's own aggregation.

Layout of a generation run's ``output_dir`` while it runs::

    output_dir/
      generate_config.json        the resolved config (a resume must match it)
      rounds/round_000007/        one finalized LeRobot dataset per finished round
      rounds/round_000008.tmp-*/  a round being written (removed on resume, once its writer is
                                  gone)

A round is written to ``round_XXXXXX.tmp-HOST-PID-TOKEN/`` with ``LeRobotDataset.create`` ...
``finalize()`` and then renamed: a rename is atomic, so a finished round is never half-written
and survives SIGKILL as a loadable one-episode dataset. When every round is there, the shards
are merged in round order with ``lerobot.datasets.aggregate.aggregate_datasets`` into
``output_dir`` itself (``meta/``, ``data/``), the merged dataset is checked (episodes and
frames), and only then are the shards removed.
"""

from __future__ import annotations

import json
import os
import secrets
import shutil
import socket
import time
from pathlib import Path

import numpy as np

from grasp_mars.data import features as F
from grasp_mars.io import UserError

ROUNDS_DIR = "rounds"
CONFIG_FILE = "generate_config.json"
SUMMARY_FILE = "round_summary.json"


def shard_dir(output_dir: Path, index: int) -> Path:
    return output_dir / ROUNDS_DIR / f"round_{index:06d}"


def finished_rounds(output_dir: Path) -> dict[int, dict]:
    """Round index -> its summary, for every finished shard."""
    out = {}
    for d in sorted((output_dir / ROUNDS_DIR).glob("round_??????")):
        if d.is_dir() and (d / SUMMARY_FILE).exists():
            out[int(d.name.split("_")[1])] = json.loads((d / SUMMARY_FILE).read_text())
    return out


HOST = socket.gethostname()
WRITER_WAIT_S = 60.0
"""How long a resume waits for a process of this host still writing a round of the folder (a
worker of a driver that was just killed finishes its write before it notices)."""


def _tmp_name(final: Path) -> str:
    """``round_XXXXXX.tmp-HOST-PID-TOKEN``: whose attempt a folder being written is."""
    return f"{final.name}.tmp-{HOST}-{os.getpid()}-{secrets.token_hex(4)}"


def _writer_alive(tmp: Path) -> int | None:
    """The pid writing ``tmp`` if it is a live process of this host (not this one), else None."""
    try:
        host, pid, _ = tmp.name.split(".tmp-", 1)[1].rsplit("-", 2)
        pid = int(pid)
    except (IndexError, ValueError):
        return None
    if host != HOST or pid == os.getpid():
        return None
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except (OSError, IndexError):
        return None  # gone
    return None if state in ("Z", "X") else pid  # a zombie writes nothing


def remove_unfinished(output_dir: Path, wait_s: float = WRITER_WAIT_S) -> list[str]:
    """Delete shards of rounds that were being written when a run died (never finished data).

    A shard still being written by a live process of this host (a worker of the killed run
    that has not noticed yet) is waited for, up to ``wait_s``: deleting it under that writer
    could leave a half-written round renamed into place. A writer still there after that is a
    one-line error; writers on other hosts cannot be asked and are not waited for."""
    deadline = time.monotonic() + wait_s
    while True:
        tmps = sorted((output_dir / ROUNDS_DIR).glob("round_??????.tmp*"))
        live = [(d, pid) for d in tmps if (pid := _writer_alive(d)) is not None]
        if not live:
            break
        if time.monotonic() > deadline:
            d, pid = live[0]
            raise UserError(
                f"{d.name} is still being written by process {pid} (an earlier run of "
                f"{output_dir} still going?); stop it, then resume"
            )
        time.sleep(0.2)
    removed = []
    for d in tmps:
        shutil.rmtree(d, ignore_errors=True)
        removed.append(d.name)
    return removed


WIDE_FEATURE = 64
"""1-D float features with more values than this get their statistics from :func:`episode_stats`
(the embedding, a view's flat depth)."""


def episode_stats(episode_data: dict, features: dict, quantile_list=None) -> dict:
    """lerobot's ``compute_episode_stats``, except for wide 1-D float features: their min, max,
    mean, std, count and quantiles come from numpy in one pass (the quantiles exact where
    lerobot's interpolate a histogram), where lerobot's loop costs ~0.4 ms per value and
    episode (a 4,096-value feature, 1.5 s an episode)."""
    from lerobot.datasets.compute_stats import DEFAULT_QUANTILES, compute_episode_stats

    wide = {
        k
        for k, f in features.items()
        if k in episode_data
        and f["dtype"] in ("float32", "float64")
        and len(f["shape"]) == 1
        and f["shape"][0] > WIDE_FEATURE
    }
    rest = {k: v for k, v in episode_data.items() if k not in wide}
    stats = compute_episode_stats(rest, features, quantile_list)
    quantiles = list(quantile_list or DEFAULT_QUANTILES)
    for k in wide:
        a = np.asarray(episode_data[k])
        mean = a.mean(0)
        qs = np.quantile(a, quantiles, axis=0) if len(a) > 1 else [mean] * len(quantiles)
        stats[k] = {"min": a.min(0), "max": a.max(0), "mean": mean, "std": a.std(0),
                    "count": np.array([len(a)])}  # fmt: skip
        for q, v in zip(quantiles, qs, strict=True):
            stats[k][f"q{int(q * 100):02d}"] = np.asarray(v, dtype=a.dtype)
    return stats


def write_episodes(root: Path, repo_id: str, features: dict, episodes, tasks=None) -> None:
    """Write a new LeRobot dataset at ``root`` (which must not exist): ``episodes`` is an
    iterable of frame lists (each frame a dict of numpy arrays, ``features`` keys);
    ``tasks`` optionally gives each episode's task string (default ``features.TASK``)."""
    from unittest import mock

    import datasets
    import lerobot.datasets.lerobot_dataset as lerobot_dataset

    datasets.disable_progress_bars()
    images = any(f["dtype"] in ("image", "video") for f in features.values())
    ds = lerobot_dataset.LeRobotDataset.create(
        repo_id=repo_id,
        fps=F.FPS,
        features=features,
        root=root,
        robot_type=F.ROBOT_TYPE,
        use_videos=False,
    )
    # stats.json once at the end, not rewritten after every episode (0.45 s an episode for a
    # view with 8,192 depth values a frame)
    with (
        mock.patch.object(lerobot_dataset, "compute_episode_stats", episode_stats),
        mock.patch.object(lerobot_dataset, "write_stats", lambda stats, root: None),
    ):
        for n, frames in enumerate(episodes):
            task = tasks[n] if tasks is not None else F.TASK
            for frame in frames:
                ds.add_frame(frame | {"task": task})
            # embed_images only embeds image/video files; with none it is a datasets.map copy
            # of the episode that cost ~0.4 s per round (2/3 of writing it), so it is skipped
            if images:  # (grasp-mars-export-lerobot's views) embedded as lerobot does
                ds.save_episode()
                continue
            with mock.patch.object(lerobot_dataset, "embed_images", lambda d: d):
                ds.save_episode()
    if ds.meta.stats is not None:
        lerobot_dataset.write_stats(ds.meta.stats, ds.meta.root)
    ds.finalize()


def write_round_shard(
    output_dir: Path, index: int, frames: list[dict], features: dict, summary: dict
) -> Path:
    """Write one round as a one-episode LeRobot dataset, atomically, in a ``.tmp`` folder of
    this attempt's own (two attempts at one round, e.g. a Ray retry beside a worker that was
    only cut off, never share one). A round already in place (by an attempt that got as far as
    its rename) is kept as it is: its content depends only on ``(seed, index)``, so the round
    is recorded once."""
    final = shard_dir(output_dir, index)
    if (final / SUMMARY_FILE).exists():
        return final
    tmp = final.with_name(_tmp_name(final))
    write_episodes(tmp, f"grasp_mars/round_{index:06d}", features, [frames])
    (tmp / SUMMARY_FILE).write_text(json.dumps(summary, default=_jsonable) + "\n")
    try:
        tmp.rename(final)
    except OSError:  # another attempt renamed first
        if not (final / SUMMARY_FILE).exists():
            raise
        shutil.rmtree(tmp)
    return final


def _append_parquet_one_file_per_source(
    df,
    src_path,
    idx,
    max_mb,
    chunk_size,
    default_path,
    contains_images=False,
    aggr_root=None,
    hf_features=None,
):
    """Stand-in for ``lerobot.datasets.aggregate.append_or_create_parquet_file``.

    lerobot 0.4.4 appends by reading the growing destination file back into pandas, concatenating
    and rewriting it: pandas cannot write our 2-D ``observation.depth`` column (nor the 2-D
    per-episode depth stats) back to parquet, and the rewrite makes merging N shards O(N^2).
    This writes each source file to a destination file of its own, with the source's own
    pyarrow schema, and keeps lerobot's chunk/file numbering; everything else (episode
    metadata, indices, stats, info) is lerobot's aggregation unchanged."""
    import pyarrow as pa
    import pyarrow.parquet as pq
    from lerobot.datasets.utils import DEFAULT_EPISODES_PATH, update_chunk_file_indices

    dst_path = aggr_root / default_path.format(chunk_index=idx["chunk"], file_index=idx["file"])
    if dst_path.exists():
        idx["chunk"], idx["file"] = update_chunk_file_indices(idx["chunk"], idx["file"], chunk_size)
        dst_path = aggr_root / default_path.format(chunk_index=idx["chunk"], file_index=idx["file"])
    if default_path == DEFAULT_EPISODES_PATH:  # rows say where their own metadata lives
        df = df.copy()
        df["meta/episodes/chunk_index"] = idx["chunk"]
        df["meta/episodes/file_index"] = idx["file"]
    dst_path.parent.mkdir(parents=True, exist_ok=True)
    # lerobot's updates touch only scalar columns (indices, timestamps): those come from its
    # updated frame; array columns (lists, and the 2-D depth that `datasets` reads as an
    # Array2D extension) are copied from the source file untouched
    table = pq.read_table(src_path)
    for name in df.columns:
        values = df[name].to_numpy()
        if values.ndim != 1 or values.dtype == object:
            if name not in table.schema.names:
                raise RuntimeError(f"merge: array column {name!r} is not in {src_path}")
            continue
        if name in table.schema.names:
            i = table.schema.get_field_index(name)
            table = table.set_column(
                i, table.schema.field(i), pa.array(values, type=table.schema.field(i).type)
            )
        else:
            table = table.append_column(name, pa.array(values))
    pq.write_table(table, dst_path)
    return idx, (idx["chunk"], idx["file"])


def _load_episodes_without_stats(local_dir: Path):
    """Stand-in for ``lerobot.datasets.utils.load_episodes`` while merging: the same columns
    (every episode column but ``stats/*``), read with pyarrow into an in-memory ``Dataset``.

    lerobot 0.4.4 reads the whole episodes file through ``datasets.Dataset.from_parquet`` (an
    Arrow cache per file, and the feature checks of our 2-D per-episode depth stats) and then
    drops the stats: about 0.3 s per shard, so merging N shards took 0.3 N s (an hour for
    10,000 rounds) before any data was copied."""
    import datasets
    import pyarrow as pa
    import pyarrow.parquet as pq
    from lerobot.datasets.utils import EPISODES_DIR

    paths = sorted((local_dir / EPISODES_DIR).glob("*/*.parquet"))
    if not paths:
        raise FileNotFoundError(f"no episode metadata in {local_dir / EPISODES_DIR}")
    tables = []
    for path in paths:
        names = pq.read_schema(path).names
        tables.append(pq.read_table(path, columns=[n for n in names if not n.startswith("stats/")]))
    return datasets.Dataset(pa.concat_tables(tables))


def merge_rounds(output_dir: Path, repo_id: str, rounds: int) -> None:
    """Merge shards 0..rounds-1 (in order) into ``output_dir`` and remove the shards."""
    from unittest import mock

    import lerobot.datasets.aggregate as lerobot_aggregate
    import lerobot.datasets.lerobot_dataset as lerobot_dataset
    from lerobot.datasets.lerobot_dataset import LeRobotDatasetMetadata

    shards = [shard_dir(output_dir, i) for i in range(rounds)]
    missing = [s.name for s in shards if not s.exists()]
    if missing:
        raise RuntimeError(f"cannot merge: rounds missing {missing[:5]}")
    staging = output_dir / ".merge"
    # leftovers of a merge that died: its inputs, the shards, are all still there
    for partial in (staging, output_dir / "meta", output_dir / "data"):
        if partial.exists():
            shutil.rmtree(partial)
    with (
        mock.patch.object(
            lerobot_aggregate, "append_or_create_parquet_file", _append_parquet_one_file_per_source
        ),
        mock.patch.object(lerobot_dataset, "load_episodes", _load_episodes_without_stats),
    ):
        lerobot_aggregate.aggregate_datasets(
            repo_ids=[f"grasp_mars/{s.name}" for s in shards],
            aggr_repo_id=repo_id,
            roots=shards,
            aggr_root=staging,
        )
        meta = LeRobotDatasetMetadata(repo_id, root=staging)
    expected_frames = sum(json.loads((s / SUMMARY_FILE).read_text())["frames"] for s in shards)
    if meta.total_episodes != rounds or meta.total_frames != expected_frames:
        raise RuntimeError(
            f"merged dataset has {meta.total_episodes} episodes / {meta.total_frames} frames, "
            f"expected {rounds} / {expected_frames}; shards kept in {output_dir / ROUNDS_DIR}"
        )
    for child in staging.iterdir():
        child.rename(output_dir / child.name)
    staging.rmdir()
    shutil.rmtree(output_dir / ROUNDS_DIR)


def is_complete(output_dir: Path) -> bool:
    return (output_dir / "meta" / "info.json").exists() and not (output_dir / ROUNDS_DIR).exists()


def _jsonable(x):
    if isinstance(x, np.generic):
        return x.item()
    raise TypeError(type(x))
