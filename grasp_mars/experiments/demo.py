"""``grasp-mars-demo`` (``make demo``): the whole pipeline at a small default scale.

The demo is ``grasp-mars-reproduce``'s small preset: :class:`DemoConfig` is the same
:class:`~grasp_mars.experiments.pipeline.PipelineConfig` with small defaults (one training seed,
full MARS only, the pile layout only, fewer candidates, no paper-faithful row, no MARS
analyses), run by the same :func:`~grasp_mars.experiments.pipeline.run_stages`:

1. record a random-policy dataset (training objects; depth-pixel picks with jitter, and
   uniform picks in 30 % of the interactions, so that it holds misses as well as grasps);
2. train the depth encoder on it, encode the dataset (``observation.environment_state``),
   probe the encoder;
3. train MARS on the encoded dataset;
4. train MARS-TD3-BC (its critic reads the heightmap at the decoded grasp point; it acts by
   ranking its actor's latent and prior latents) and the baselines (``--baselines``);
5. train lerobot's own ACT on the successful interactions (``lerobot-train`` on the dataset
   exported by ``grasp-mars-export-lerobot``);
6. evaluate all of them plus the oracle (ceiling), the random policies (floor) and the shipped
   ``results/pretrained/mars_td3bc`` (trained at full scale) on pile rounds of test objects,
   under the paper's protocol (an observation every 16 waypoints, the arm parked) and under
   random intervals U{1..16} (intermittent control: the next observation after 1..16
   waypoints, wherever the arm is; ``--eval_intervals``), each round replayed to ``.rrd``;
7. print the comparison table (rows named by method), the bar chart's path and the replays'
   folder.

What differs from ``grasp-mars-reproduce`` is the end: no report, diagnostics or
``pretrained/`` (at this scale their numbers mean nothing, and a report would refuse to
overwrite ``results/``), but a ``grasp-mars-compare`` table and bar chart. ``--full=true`` runs
the real experiment's scale instead (hours on 2 CPU cores). Every stage is cached by its
settings (:mod:`grasp_mars.experiments.stages`), so an interrupted demo resumes where it stopped
and a changed flag only reruns what depends on it.
"""

from __future__ import annotations

import json
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

from grasp_mars.apps.compare import compare
from grasp_mars.experiments.aggregate import label
from grasp_mars.experiments.methods import AT, at, interval_of, interval_words
from grasp_mars.experiments.pipeline import PipelineConfig, check, run_stages
from grasp_mars.experiments.stages import Timings, eval_stage, fresh, key
from grasp_mars.io import UserError
from grasp_mars.policies.factory import BASELINES, PolicySpec
from grasp_mars.rollout.loop import IntervalConfig
from grasp_mars.rollout.runner import runner_session
from grasp_mars.training.encoder import TrainEncoderConfig
from grasp_mars.training.train import DEFAULT_STEPS

FULL = {
    "dataset_rounds": 300,
    "encoder_steps": TrainEncoderConfig.steps,
    "mars_steps": DEFAULT_STEPS["mars"],
    "td3bc_steps": DEFAULT_STEPS["mars_td3bc"],
    "rounds": 15,
    "act_steps": PipelineConfig.act_steps,
    "diffusion_steps": PipelineConfig.diffusion_steps,
    "lerobot_batch_size": PipelineConfig.lerobot_batch_size,
}
"""--full=true: the real experiment's scale, with every training command's own defaults."""

PRETRAINED = "pretrained_mars_td3bc"
"""The demo's row of the shipped policy."""


@dataclass
class DemoConfig(PipelineConfig):
    """Run the whole pipeline (small by default, --full=true for the real experiment): the
    reproduce pipeline's small preset, every one of its flags available (--workers, --backend,
    --ray.*: where its rounds run, one Ray session for every stage)."""

    output_dir: str = "outputs/demo"
    """Folder for every stage's results (one subfolder per stage and settings)."""
    full: bool = False
    """Use the real experiment's scale (overrides dataset_rounds, encoder_steps, mars_steps,
    td3bc_steps, rounds, act_steps, diffusion_steps and lerobot_batch_size)."""
    pretrained: str = "results/pretrained/mars_td3bc"
    """Also evaluate this shipped policy folder (trained by make reproduce at full scale) on
    the same rounds, with replays: a policy that grasps ('' = skip)."""
    dataset_rounds: int = 6
    """Rounds of the random-policy dataset."""
    dataset_seed: int = 1
    """Generation seed of the dataset (evaluation scenes never repeat generated ones)."""
    encoder_steps: int = 150
    """Training steps of the depth encoder (the real one, 2000 on 100+ rounds)."""
    mars_steps: int = 300
    """Training steps of MARS."""
    mars_analysis: bool = False
    """Analyse the MARS model on held-out episodes (off by default, as at this scale there are
    hardly any)."""
    td3bc_steps: int = 300
    """Training steps of each TD3-BC policy."""
    seeds: list[int] = field(default_factory=lambda: [0])
    """Training seeds (one by default, as the demo shows the pipeline, not a spread)."""
    variants: list[str] = field(default_factory=lambda: ["mars"])
    """MARS latent spaces to train MARS-TD3-BC on (mars, no_v, no_dynamics, plain_vae)."""
    baselines: list[str] = field(default_factory=lambda: list(BASELINES))
    """TD3-BC baselines (td3bc, multistep_td3bc, dense_td3bc, frameskip_td3bc; all four in the
    demo, whose rows show every kind)."""
    random_rows: bool = True
    """Also evaluate the random policies (the floor, and the policy that recorded the data)."""
    candidates: int = 16
    """MARS-TD3-BC ranks its actor's latent and this many prior latents with the critic."""
    refine_iters: int = 1
    """Cross-entropy rounds over the critic after the candidates."""
    paper_row: bool = False
    """Also train and evaluate the paper-faithful MARS-TD3-BC (row mars_td3bc_paper)."""
    packed: bool = False
    """Also evaluate MARS-TD3-BC, the oracle, the heightmap rule and the random policies on
    the packed layout."""
    unseen: bool = False
    """Also evaluate MARS-TD3-BC, the oracle and the heightmap rule on the unseen family."""
    rounds: int = 3
    """Evaluation rounds per policy (the protocol's 15 with --full=true)."""
    rerun: bool = True
    """Write a Rerun replay of every evaluated round."""
    interval_study: list[str] = field(default_factory=list)
    """The interval study's extra intervals (none in the demo, whose rows show both kinds)."""
    latent_dims: list[int] = field(default_factory=list)
    """The latent-dimension study's sizes (none in the demo)."""
    oracle_intervals: list[str] = field(default_factory=list)
    """More intervals of the oracle (none in the demo)."""
    lerobot_baselines: list[str] = field(default_factory=lambda: ["act_successes"])
    """lerobot's own policies to train with lerobot-train and evaluate (act_all,
    act_successes, diffusion_successes, act_successes_heightmap; [] for none)."""
    act_steps: int = 100
    """lerobot-train steps of each ACT."""
    diffusion_steps: int = 100
    """lerobot-train steps of Diffusion Policy."""
    lerobot_batch_size: int = 8
    """lerobot-train batch size of every lerobot baseline (a quarter of the time of batch 32)."""


def apply_full(cfg: DemoConfig) -> DemoConfig:
    """``cfg`` at the real experiment's scale when ``--full=true``."""
    if cfg.full:
        for k, v in FULL.items():
            setattr(cfg, k, v)
    return cfg


def _pretrained(cfg: DemoConfig, timings: Timings) -> list[dict]:
    """The shipped policy evaluated on the demo's scenes (the first training seed's), under the
    protocol and every one of ``eval_intervals``."""
    if not cfg.pretrained:
        return []
    src = Path(cfg.pretrained)
    ident = f"pretrained_{key(p=str(src.resolve()), m=(src / 'config.json').stat().st_mtime)}"
    t0 = time.perf_counter()
    spec = PolicySpec(path=str(src))
    root = Path(cfg.output_dir)
    rows = []
    for interval in ["fixed16", *cfg.eval_intervals]:
        iv = None if interval == "fixed16" else IntervalConfig.parse(interval)
        name = at(PRETRAINED, interval)
        e = eval_stage(root, name, spec, ident, cfg.rounds, cfg.eval_seed, cfg.rerun,
                       runner=cfg, interval=iv)  # fmt: skip
        rows.append({"method": name, "seed": -1, "dir": str(src), "eval": str(e)})
    timings.add("pretrained", time.perf_counter() - t0)
    return rows


def row_label(method: str, cfg: DemoConfig) -> str:
    """A comparison row's name: the method's (with this run's settings), or the shipped one's,
    with its interval when not the protocol's."""
    if AT in method:
        stem = method.split(AT, 1)[0]
        return f"{row_label(stem, cfg)}, {interval_words(interval_of(method))}"
    if method == PRETRAINED:
        return f"MARS-TD3-BC, shipped {cfg.pretrained} (full scale)"
    return label(method, asdict(cfg))


def demo(cfg: DemoConfig) -> dict:
    apply_full(cfg)
    check(cfg)
    if cfg.pretrained and not (Path(cfg.pretrained) / "config.json").is_file():
        raise UserError(f"--pretrained={cfg.pretrained} is not a policy folder (no config.json)")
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
        runs = run_stages(cfg, timings)
        shipped = _pretrained(cfg, timings)
    # the learned policies first, then the shipped one, then the ceiling and the floors; the
    # protocol's rows before each other interval's
    evals = [e for e in runs.evals if e["seed"] is not None] + shipped
    evals += [e for e in runs.evals if e["seed"] is None]
    order = ["fixed16", *cfg.eval_intervals]
    evals.sort(key=lambda e: order.index(i) if (i := interval_of(e["method"])) in order else 99)
    dirs = [e["eval"] for e in evals]
    cmp_dir = root / f"comparison_{key(e=[Path(d).name for d in dirs])}"
    fresh(cmp_dir)
    print("\n== comparison ==")
    result = compare(dirs, str(cmp_dir), labels=[row_label(e["method"], cfg) for e in evals])
    timings.add("total", time.perf_counter() - t_start)
    print(f"bar chart: {cmp_dir / 'comparison.png'}")
    if cfg.rerun:
        print(f"replays: {root}/eval_*/replays/round_NNN.rrd  (open with: rerun FILE.rrd)")
    print("wall time (s): " + ", ".join(f"{k} {v:.0f}" for k, v in timings.values.items()))
    (cmp_dir / "demo_timings.json").write_text(json.dumps(timings.values, indent=2) + "\n")
    return result | {"timings": timings.values}
