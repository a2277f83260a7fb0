"""What one round costs the driver, the object store and the disk, and how the final merge and
the first load scale with the number of rounds (the figures of docs/cluster.md).

    python scripts/bench_scale.py 200     # 200 one-interaction, one-object rounds (~1.5 min)

Generates N small rounds with 2 local workers and times the merge and the first
``LeRobotDataset`` load of the result; then records one round of the default generation config
without writing it (as a Ray worker that does not see the output folder sends it back) and
reports its pickled size, the driver's write time and the shard's files and bytes. Prints one
JSON line.
"""

from __future__ import annotations

import argparse
import json
import os
import pickle
import tempfile
import time
from pathlib import Path

import grasp_mars  # noqa: F401  (sets HF_HUB_OFFLINE before lerobot is imported)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("rounds", type=int, help="small rounds to generate and merge")
    args = ap.parse_args()
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    from grasp_mars.apps import generate as G
    from grasp_mars.data import features as F
    from grasp_mars.data import writer

    tmp = Path(tempfile.mkdtemp())
    os.environ.setdefault("HF_DATASETS_CACHE", str(tmp / "hf_cache"))
    many = tmp / "many"
    cfg = G.GenerateConfig(
        output_dir=str(many), rounds=args.rounds, workers=2, seed=0, interactions=1
    )
    cfg.scene.num_objects = 1
    out: dict = {"rounds": args.rounds}
    merge = writer.merge_rounds

    def timed_merge(*a):
        t0 = time.perf_counter()
        merge(*a)
        out["merge_s"] = time.perf_counter() - t0

    writer.merge_rounds = timed_merge
    try:
        G.generate(cfg)
    finally:
        writer.merge_rounds = merge
    t0 = time.perf_counter()
    ds = LeRobotDataset(f"grasp_mars/{many.name}", root=many)
    out["first_load_s"] = time.perf_counter() - t0
    out["frames"] = ds.num_frames
    out["data_files"] = sum(1 for _ in (many / "data").rglob("*.parquet"))
    out["files"] = sum(1 for f in many.rglob("*") if f.is_file())

    # one default round, handed back instead of written (probe that nobody wrote)
    G._init_worker(G.GenerateConfig(output_dir=str(many), seed=0), str(many), str(tmp / "none"))
    summary, frames = G._record(0)
    out["default_round_frames"] = len(frames)
    out["default_round_pickled_mb"] = len(pickle.dumps((summary, frames), protocol=5)) / 1e6
    out["default_round_summary_kb"] = len(json.dumps(summary, default=float)) / 1e3
    shards = tmp / "shards"
    (shards / writer.ROUNDS_DIR).mkdir(parents=True)
    feats = F.dataset_features(*frames[0][F.DEPTH].shape)
    for i in range(2):  # the second write is the warm one
        t0 = time.perf_counter()
        writer.write_round_shard(shards, i, frames, feats, summary)
        out[f"driver_write_s_{i + 1}"] = time.perf_counter() - t0
    shard = writer.shard_dir(shards, 1)
    out["shard_files"] = sum(1 for f in shard.rglob("*") if f.is_file())
    out["shard_mb"] = sum(f.stat().st_size for f in shard.rglob("*") if f.is_file()) / 1e6
    print(json.dumps(out))


if __name__ == "__main__":
    main()
