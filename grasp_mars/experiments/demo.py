"""``grasp-mars-demo`` (``make demo``): the whole pipeline at a small default scale.

1. record a random-policy dataset (training objects; depth-pixel picks with jitter, and
   uniform picks in 30 % of the interactions, so that it holds misses as well as grasps);
2. train the depth encoder on it, encode the dataset (``observation.state``), probe the encoder;
3. train MARS on the encoded dataset;
4. train MARS-TD3-BC (its critic reads the heightmap at the decoded grasp point; it acts by
   ranking its actor's latent and prior latents) and the four baselines (td3bc, multistep,
   dense, frameskip);
5. train lerobot's own ACT on the successful interactions (``lerobot-train`` on the dataset
   exported by ``grasp-mars-export-lerobot``);
6. evaluate all of them plus the oracle (ceiling), the random policies (floor) and the shipped
   ``results/pretrained/mars_td3bc`` (trained at full scale) on pile rounds of test objects,
   each round replayed to ``.rrd``;
7. print the comparison table, the bar chart's path and the replays' folder.

The demo is ``grasp-mars-reproduce``'s small preset (:func:`reproduce_config`): one training
seed, full MARS only, the pile layout only, fewer candidates, run by the same
:func:`~grasp_mars.experiments.reproduce.run_stages`. What differs is the end: no MARS analyses,
no report, diagnostics or ``pretrained/`` (at this scale their numbers mean nothing, and a
report would refuse to overwrite ``results/``), but a ``grasp-mars-compare`` table and bar chart.

``--full=true`` runs the real experiment's scale instead (300 rounds, 2,000 encoder and MARS
steps, 3,000 TD3-BC steps, reproduce's lerobot steps, 15 evaluation rounds; hours on 2 CPU
cores); ``grasp-mars-reproduce`` runs the paper's whole comparison (ablations, three seeds,
the report). Every stage is cached by its settings (:mod:`grasp_mars.experiments.stages`), so
an interrupted demo resumes where it stopped and a changed flag only reruns what depends on
it.
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass, field
from pathlib import Path

from grasp_mars.apps.compare import compare
from grasp_mars.experiments.reproduce import ReproduceConfig, check, run_stages
from grasp_mars.experiments.stages import Timings, eval_stage, fresh, key, runner_fields
from grasp_mars.io import UserError
from grasp_mars.policies.factory import BASELINES, PolicySpec
from grasp_mars.rollout.runner import RunnerConfig, runner_session
from grasp_mars.training.encoder import TrainEncoderConfig
from grasp_mars.training.train import DEFAULT_STEPS

FULL = {
    "dataset_rounds": 300,
    "encoder_steps": TrainEncoderConfig.steps,
    "mars_steps": DEFAULT_STEPS["mars"],
    "td3bc_steps": DEFAULT_STEPS["mars_td3bc"],
    "rounds": 15,
}
"""--full=true: the real experiment's scale, with every training command's own defaults."""


@dataclass
class DemoConfig(RunnerConfig):
    """Run the whole pipeline (small by default, --full=true for the real experiment;
    --workers, --backend, --ray.*: where its rounds run, one Ray session for every stage)."""

    workers: int = 2
    """Workers for the dataset's rounds and for every evaluation's rounds (local processes, or
    Ray workers with --backend=ray)."""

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
    lerobot_steps: int = 100
    """lerobot-train steps of each lerobot baseline (with --full=true, grasp-mars-reproduce's
    act_steps and diffusion_steps)."""
    rounds: int = 3
    """Evaluation rounds per policy (the protocol's 15 with --full=true)."""
    dataset_seed: int = 1
    """Generation seed of the dataset (evaluation scenes never repeat generated ones)."""
    seed: int = 0
    """Seed of training and of the evaluation rounds."""
    baselines: list[str] = field(default_factory=lambda: list(BASELINES))
    """TD3-BC baselines to train and evaluate next to mars_td3bc."""
    lerobot_baselines: list[str] = field(default_factory=lambda: ["act_successes"])
    """lerobot's own policies to train with lerobot-train and evaluate (act_all,
    act_successes, diffusion_successes; [] for none)."""
    rerun: bool = True
    """Write a Rerun replay of every evaluated round."""
    candidates: int = 16
    """MARS-TD3-BC ranks its actor's latent and this many prior latents with the critic."""
    refine_iters: int = 1
    """Cross-entropy rounds over the critic after the candidates."""
    pretrained: str = "results/pretrained/mars_td3bc"
    """Also evaluate this shipped policy folder (trained by make reproduce at full scale) on
    the same rounds, with replays: a policy that grasps ('' = skip)."""


def reproduce_config(cfg: DemoConfig) -> ReproduceConfig:
    """The reproduce settings the demo runs: its sizes and seeds, one training seed, full MARS
    only, the pile layout only, no paper-faithful row (``--full=true`` already applied to
    ``cfg``)."""
    return ReproduceConfig(
        output_dir=cfg.output_dir,
        dataset_rounds=cfg.dataset_rounds,
        dataset_seed=cfg.dataset_seed,
        **runner_fields(cfg),
        encoder_steps=cfg.encoder_steps,
        mars_steps=cfg.mars_steps,
        td3bc_steps=cfg.td3bc_steps,
        seeds=[cfg.seed],
        variants=["mars"],
        baselines=list(cfg.baselines),
        lerobot_baselines=list(cfg.lerobot_baselines),
        act_steps=ReproduceConfig.act_steps if cfg.full else cfg.lerobot_steps,
        diffusion_steps=ReproduceConfig.diffusion_steps if cfg.full else cfg.lerobot_steps,
        candidates=cfg.candidates,
        refine_iters=cfg.refine_iters if cfg.candidates else 0,
        paper_row=False,
        packed=False,
        rounds=cfg.rounds,
        eval_seed=cfg.seed,
        rerun=cfg.rerun,
    )


def demo(cfg: DemoConfig) -> dict:
    if cfg.full:
        for k, v in FULL.items():
            setattr(cfg, k, v)
    rcfg = reproduce_config(cfg)
    check(rcfg)
    t_start = time.perf_counter()
    root = Path(cfg.output_dir)
    print(
        f"grasp_mars demo -> {root}\n  scale: {cfg.dataset_rounds}-round dataset, encoder "
        f"{cfg.encoder_steps} steps, MARS {cfg.mars_steps} steps, TD3-BC {cfg.td3bc_steps} steps "
        f"per policy, {cfg.rounds} evaluation rounds per policy"
        + ("" if cfg.full else " (small: the numbers only show the pipeline works; --full=true)")
    )
    timings = Timings()
    with runner_session(cfg):  # one Ray instance, every stage
        runs = run_stages(rcfg, timings, encoder_seed=cfg.seed, analyse=False)
        if cfg.pretrained:
            src = Path(cfg.pretrained)
            if not (src / "config.json").is_file():
                raise UserError(f"--pretrained={src} is not a policy folder (no config.json)")
            spec = PolicySpec(path=str(src))
            mtime = (src / "config.json").stat().st_mtime
            ident = f"pretrained_{key(p=str(src.resolve()), m=mtime)}"
            t0 = time.perf_counter()
            e = eval_stage(
                root,
                "pretrained_mars_td3bc",
                spec,
                ident,
                cfg.rounds,
                cfg.seed,
                cfg.rerun,
                runner=cfg,
            )
            timings.add("pretrained", time.perf_counter() - t0)
            runs.evals.append({"method": "pretrained", "seed": -1, "dir": str(src), "eval": str(e)})
    # the learned policies first, then the ceiling and the floor
    evals = [e["eval"] for e in runs.evals if e["seed"] is not None]
    evals += [e["eval"] for e in runs.evals if e["seed"] is None]
    cmp_dir = root / f"comparison_{key(e=[Path(e).name for e in evals])}"
    fresh(cmp_dir)
    print("\n== comparison ==")
    result = compare(evals, str(cmp_dir))
    timings.add("total", time.perf_counter() - t_start)
    print(f"bar chart: {cmp_dir / 'comparison.png'}")
    if cfg.rerun:
        print(f"replays: {root}/eval_*/replays/round_NNN.rrd  (open with: rerun FILE.rrd)")
    print("wall time (s): " + ", ".join(f"{k} {v:.0f}" for k, v in timings.values.items()))
    (cmp_dir / "demo_timings.json").write_text(json.dumps(timings.values, indent=2) + "\n")
    return result | {"timings": timings.values}
