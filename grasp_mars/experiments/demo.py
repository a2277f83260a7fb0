"""``grasp-mars-demo`` (``make demo``): the whole pipeline at a small default scale.

1. record a random-policy dataset (training objects, depth-pixel picks);
2. train the depth encoder on it, encode the dataset (``observation.state``), probe the encoder;
3. train MARS on the encoded dataset;
4. train MARS-TD3-BC and the four baselines (td3bc, multistep, dense, frameskip);
5. evaluate all of them plus the oracle (ceiling) and the random policy (floor) on pile rounds
   of test objects, each round replayed to ``.rrd``;
6. print the comparison table, the bar chart's path and the replays' folder.

``--full=true`` runs the real experiment's scale instead (300 rounds, 2,000 encoder and MARS
steps, 3,000 TD3-BC steps, 15 evaluation rounds; hours on 2 CPU cores); ``grasp-mars-reproduce``
runs the paper's whole comparison (ablations, three seeds, the report). Every stage is cached
by its settings (:mod:`grasp_mars.experiments.stages`), so an interrupted demo resumes where it
stopped and a changed flag only reruns what depends on it.
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass, field
from pathlib import Path

from grasp_mars.data.loading import DatasetSpec
from grasp_mars.evaluation.compare import compare
from grasp_mars.experiments.stages import (
    Timings,
    dataset_stage,
    encoder_stage,
    eval_stage,
    fresh,
    key,
    policy_config,
    train_stage,
)
from grasp_mars.policies.factory import PolicySpec
from grasp_mars.policies.registry import BASELINES
from grasp_mars.training.encoder import TrainEncoderConfig
from grasp_mars.training.train import DEFAULT_STEPS, TrainConfig

FULL = {
    "dataset_rounds": 300,
    "encoder_steps": TrainEncoderConfig.steps,
    "mars_steps": DEFAULT_STEPS["mars"],
    "td3bc_steps": DEFAULT_STEPS["mars_td3bc"],
    "rounds": 15,
}
"""--full=true: the real experiment's scale, with every training command's own defaults."""


@dataclass
class DemoConfig:
    """Run the whole pipeline (small by default, --full=true for the real experiment)."""

    output_dir: str = "outputs/demo"
    """Folder for every stage's results (one subfolder per stage and settings)."""
    full: bool = False
    """Use the real experiment's scale (overrides the five sizes below)."""
    dataset_rounds: int = 6
    """Rounds of the random-policy dataset."""
    encoder_steps: int = 300
    """Training steps of the depth encoder (the real one, 2000 on 100+ rounds)."""
    mars_steps: int = 300
    """Training steps of MARS."""
    td3bc_steps: int = 300
    """Training steps of each TD3-BC policy."""
    rounds: int = 3
    """Evaluation rounds per policy (the protocol's 15 with --full=true)."""
    dataset_seed: int = 1
    """Generation seed of the dataset (evaluation scenes never repeat generated ones)."""
    workers: int = 2
    """Worker processes for the dataset."""
    seed: int = 0
    """Seed of training and of the evaluation rounds."""
    baselines: list[str] = field(default_factory=lambda: list(BASELINES))
    """TD3-BC baselines to train and evaluate next to mars_td3bc."""
    rerun: bool = True
    """Write a Rerun replay of every evaluated round."""


def demo(cfg: DemoConfig) -> dict:
    if cfg.full:
        for k, v in FULL.items():
            setattr(cfg, k, v)
    t_start = time.perf_counter()
    root = Path(cfg.output_dir)
    print(
        f"grasp_mars demo -> {root}\n  scale: {cfg.dataset_rounds}-round dataset, encoder "
        f"{cfg.encoder_steps} steps, MARS {cfg.mars_steps} steps, TD3-BC {cfg.td3bc_steps} steps "
        f"per policy, {cfg.rounds} evaluation rounds per policy"
        + ("" if cfg.full else " (small: the numbers only show the pipeline works; --full=true)")
    )
    timings = Timings()

    # 1. dataset
    t0 = time.perf_counter()
    data_dir = dataset_stage(root, cfg.dataset_rounds, cfg.dataset_seed, cfg.workers)
    timings.add("dataset", time.perf_counter() - t0)

    # 2. encoder, encoded dataset, probe
    t0 = time.perf_counter()
    _, encoded, _ = encoder_stage(root, data_dir, cfg.encoder_steps, cfg.seed)
    timings.add("encoder", time.perf_counter() - t0)

    # 3. MARS, 4. the TD3-BC family
    t0 = time.perf_counter()
    def train_cfg(kind: str, steps: int, **fields) -> TrainConfig:
        return TrainConfig(
            dataset=DatasetSpec(root=str(encoded)),
            policy=policy_config(kind, **fields),
            steps=steps,
            seed=cfg.seed,
            save_every=0,
        )

    mars_dir = root / f"mars_{key(d=encoded.name, steps=cfg.mars_steps, seed=cfg.seed)}"
    train_stage(mars_dir, train_cfg("mars", cfg.mars_steps))
    timings.add("mars", time.perf_counter() - t0)
    t0 = time.perf_counter()
    policies = {}
    for kind in ["mars_td3bc", *cfg.baselines]:
        upstream = mars_dir.name if kind == "mars_td3bc" else encoded.name
        out = root / f"{kind}_{key(u=upstream, steps=cfg.td3bc_steps, seed=cfg.seed)}"
        extra = {"mars_path": str(mars_dir)} if kind == "mars_td3bc" else {}
        train_stage(out, train_cfg(kind, cfg.td3bc_steps, **extra))
        policies[kind] = out
    timings.add("td3bc", time.perf_counter() - t0)

    # 5. evaluations, 6. comparison
    t0 = time.perf_counter()
    specs = [(k, PolicySpec(path=str(p))) for k, p in policies.items()]
    specs += [("oracle", PolicySpec(type="oracle")), ("random", PolicySpec(type="random"))]
    specs[-1][1].random.pick = "depth"
    evals = []
    for name, spec in specs:
        ident = policies[name].name if name in policies else name
        evals.append(eval_stage(root, name, spec, ident, cfg.rounds, cfg.seed, cfg.rerun))
    timings.add("evaluate", time.perf_counter() - t0)
    cmp_dir = root / f"comparison_{key(e=[e.name for e in evals])}"
    fresh(cmp_dir)
    print("\n== comparison ==")
    result = compare([str(e) for e in evals], str(cmp_dir))
    timings.add("total", time.perf_counter() - t_start)
    print(f"bar chart: {cmp_dir / 'comparison.png'}")
    if cfg.rerun:
        print(f"replays: {root}/eval_*/replays/round_NNN.rrd  (open with: rerun FILE.rrd)")
    print("wall time (s): " + ", ".join(f"{k} {v:.0f}" for k, v in timings.values.items()))
    (cmp_dir / "demo_timings.json").write_text(json.dumps(timings.values, indent=2) + "\n")
    return result | {"timings": timings.values}
