"""The experiments' pipeline: the stage settings every preset shares (:class:`PipelineConfig`)
and :func:`run_stages`, which trains and evaluates every row of the method table
(:mod:`grasp_mars.experiments.methods`) a config selects.

1. a random-policy dataset (training objects) of ``dataset_rounds`` rounds;
2. the depth encoder, the encoded dataset and the encoder probe;
3. for every training seed: each selected MARS latent space (MARS and its ablations), analysed on
   the held-out episodes when ``mars_analysis``; then the rows that act in it (MARS-TD3-BC and
   its variants; ``mars_td3bc_lerobot``, the headline trained by ``lerobot-train`` on the
   dataset's chunk view, the comparison seeds), then the TD3-BC baselines, each evaluated right
   after its training;
4. the scripted rows (oracle, random policies) first, on every training seed's scenes;
5. lerobot's policies last (:mod:`grasp_mars.experiments.lerobot_stages`), one training seed,
   evaluated on every training seed's scenes.

``grasp-mars-reproduce`` (:mod:`~.reproduce`) runs it at the paper's scale and writes the report;
``grasp-mars-demo`` (:mod:`~.demo`) is its small preset. Every stage is cached by its settings
(:mod:`~.stages`), so an interrupted run resumes where it stopped and a changed flag reruns only
what depends on it.
"""

from __future__ import annotations

import copy
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

from grasp_mars.analysis.mars_analysis import AnalyzeMarsConfig, PolicyPath, analyze_mars
from grasp_mars.constants import ACTION_DIM
from grasp_mars.data.loading import DatasetSpec
from grasp_mars.experiments import lerobot_stages
from grasp_mars.experiments.methods import (
    ACTOR,
    BASELINE,
    CRITICS,
    HEADLINE,
    LEROBOT_BASELINES,
    LEROBOT_TRAIN,
    MARS,
    METHODS,
    PROTOCOL,
    RUN_CRITIC,
    SCRIPTED,
    SELECT,
    SPLITS,
    VARIANTS,
    at,
    selected,
    split_row,
)
from grasp_mars.experiments.stages import (
    DEPTH_PICK,
    Runs,
    Timings,
    dataset_stage,
    done,
    encoder_stage,
    eval_stage,
    fresh,
    key,
    policy_config,
    recording_policy,
    train_stage,
)
from grasp_mars.io import UserError
from grasp_mars.policies.factory import BASELINES, PolicySpec
from grasp_mars.policies.mars.configuration_mars import ENCODER_STATES, MarsConfig
from grasp_mars.policies.scripted import RandomPolicy
from grasp_mars.policies.td3bc.configuration_td3bc import GRASP_MAP_GLOBAL, TD3BCConfig
from grasp_mars.rollout.loop import IntervalConfig
from grasp_mars.rollout.runner import RunnerConfig
from grasp_mars.training.encoder import TrainEncoderConfig
from grasp_mars.training.train import DEFAULT_STEPS, TrainConfig

EVAL_SCENES = ("per_seed", "shared")
"""How the training seeds' policies meet evaluation scenes (``PipelineConfig.eval_scenes``)."""

REPORT_LEROBOT = ("act_successes",)
"""The lerobot baselines of the full comparison (``make reproduce-full``;
``PipelineConfig.lerobot_baselines``): ACT on the successful interactions, the cheapest (about
11 min of lerobot-train). The other two of the fixed-protocol report, ACT on every interaction
(44 min) and Diffusion Policy (27 min), grasped 0.170 and 0.296 there (3 evaluation seeds), far
below the headline, and are one flag away."""


STUDY_METHODS = ("oracle", HEADLINE, "multistep_td3bc")
"""The rows the interval study may run (``PipelineConfig.study_rows``, the paper's App. C.5)."""
STUDY_INTERVALS = ("fixed4", "fixed8", "fixed12", "random4", "random8", "random12")
"""The interval study's intervals besides fixed16 and random16 (the main rows')."""
LATENT_ROW = "mars_td3bc_z{}"
"""The latent-dimension study's rows (``PipelineConfig.latent_dims``, App. C.6): MARS-TD3-BC
on a MARS latent space of that many dimensions."""
FULL_COMPARISON = {
    "variants": ["mars", "no_v", "no_dynamics", "plain_vae", "fixed_wrist"],
    "baselines": ["td3bc", "multistep_td3bc", "dense_td3bc", "frameskip_td3bc"],
    "lerobot_baselines": list(REPORT_LEROBOT),
    "interval_study": list(STUDY_INTERVALS),
    "latent_dims": [2, 4, 8, 16],
    "oracle_intervals": ["fixed8"],
    "random_rows": True,
}
"""The paper's whole comparison, beyond the goal's rows that ``make reproduce`` runs within 2 h:
MARS's ablations, the single-step baselines, lerobot's ACT, the interval and latent-dimension
studies, the oracle every 8 waypoints and the random policies (``make reproduce-full`` passes
these flags; about 3.3 h on 2 cores, resumable: every stage is cached)."""


def recipe(any_interval: bool, kind: str) -> dict:
    """The policy config fields of ``--policy.type=kind`` under the any-interval recipe
    (``PipelineConfig.any_interval``; {} under the fixed protocol's): every learned policy reads
    the arm's own state and outputs the gripper command; MARS and the sequence policies learn the
    recording policy's 16-waypoint plans and act by following them (``--policy.execution``)."""
    if not any_interval:
        return {}
    if kind == "mars":
        return {"segments": "plan", "robot_state": True, "action_dim": ACTION_DIM}
    fields: dict = {"robot_state": True}
    if kind != "mars_td3bc":  # it takes the gripper from its MARS model
        fields["gripper"] = True
    if kind in ("mars_td3bc", "multistep_td3bc"):
        fields |= {"segments": "plan", "execution": "follow"}
    return fields


@dataclass
class PipelineConfig(RunnerConfig):
    """The stages' settings (--workers, --backend, --ray.*: where the dataset's and every
    evaluation's rounds run, one Ray session for every stage; no result depends on them)."""

    workers: int = 2
    """Workers for the dataset's rounds and for every evaluation's rounds (local processes, or
    Ray workers with --backend=ray)."""

    output_dir: str = "outputs/reproduce"
    """Folder of every stage's results (one subfolder per stage and settings; reused)."""
    any_interval: bool = True
    """The recipe for intermittent control at any interval. The dataset records a mix of
    intervals (dataset_intervals), every learned policy reads the arm's own state (hand x, y, z,
    gripper width) and outputs the gripper command with every waypoint, MARS and the sequence
    policies (MARS-TD3-BC, multistep TD3-BC) learn the recording policy's 16-waypoint plans and
    follow them across observations (--policy.execution=follow). false gives the fixed
    protocol's recipe (3-d hand targets under the 4-phase gripper commands, the image
    embedding alone, one chunk per interaction, every observation replacing the sequence),
    under which no policy grasps at other intervals."""
    dataset_intervals: list[str] = field(default_factory=lambda: ["fixed16", "random16"])
    """Intervals of the dataset's rounds, one drawn per round (--interval.mix; fixed16 alone =
    the protocol's)."""
    eval_intervals: list[str] = field(default_factory=lambda: ["random16"])
    """Intervals every pile row is also evaluated under, beside the protocol's fixed16 (rows
    NAME@random16; [] for the protocol alone)."""
    oracle_intervals: list[str] = field(default_factory=list)
    """More intervals the oracle is evaluated under at full rounds on every training seed's
    scenes, as under eval_intervals (rows oracle@fixed8): the ceiling of the intermittent goal
    (DR >= 0.90 under U{1..16} and every 8 waypoints; fixed8 in make reproduce-full)."""
    comparison_seeds: int = 1
    """Training seeds (the first of seeds) of every trained row but the headline MARS-TD3-BC,
    which runs every seed; the scripted rows but the oracle meet those seeds' scenes. 1 keeps
    the run within 2 h on 2 cores; len(seeds) gives every row the spread."""
    interval_study: list[str] = field(default_factory=list)
    """The interval study (App. C.5 of the paper), the oracle, MARS-TD3-BC and multistep TD3-BC
    of the first training seed also evaluated under these intervals (with fixed16 and
    eval_intervals, the sensitivity figure of the report; [] skips it, as make reproduce does
    to fit 2 h; make reproduce-full runs fixed4, fixed8, fixed12, random4, random8, random12)."""
    study_rows: list[str] = field(default_factory=lambda: ["oracle", HEADLINE])
    """Rows of the interval study (oracle, mars_td3bc, multistep_td3bc). Multistep TD3-BC is
    left out by default to fit 2 h; its answer is known. By hand (training seed 0, 15 rounds)
    it grasped 0.030, 0.015 and 0.008 every 4 and 8 waypoints and under U{1..8}, and its
    fixed16 and random16 rows stay in the tables (each of its 10-round points costs about
    1.3 min, as its failing rounds run to the waypoint budget)."""
    study_rounds: int = 10
    """Evaluation rounds of each point the two studies add (the rows they share with the
    tables keep rounds): a sweep reads a trend, and 10 rounds instead of 15 keep the run within
    2 h on 2 cores (about ±0.04 of noise per point instead of ±0.035)."""
    latent_dims: list[int] = field(default_factory=list)
    """The latent-dimension study (App. C.6), MARS-TD3-BC of the first training seed on MARS
    latent spaces of these sizes, evaluated under the first of eval_intervals (the headline's
    own size, 8, is the headline's row; [] skips it, as make reproduce does to fit 2 h; make
    reproduce-full runs 2, 4, 8, 16)."""
    dataset_rounds: int = 400
    """Rounds of the random-policy dataset (about 4.9 s each with 2 workers on 2 cores; 400
    rounds hold about 47,000 frames and 3,000 grasp attempts)."""
    dataset_seed: int = 0
    """Generation seed of the dataset (evaluation scenes never repeat generated ones)."""
    encoder_steps: int = TrainEncoderConfig.steps
    """Training steps of the depth encoder (grasp-mars-train-encoder's default)."""
    encoder_seed: int = 0
    """Training seed of the depth encoder (one encoder for every training seed)."""
    mars_steps: int = DEFAULT_STEPS["mars"]
    """Training steps of each MARS model (grasp-mars-train's default for mars)."""
    mars_encoder_states: str = MarsConfig.encoder_states
    """MARS's encoder condition (MarsConfig's default), sequence (s_t..s_t+c, the paper's) |
    endpoints | start (s_t only; smaller, 4x faster, and the lowest held-out reconstruction
    error on our data)."""
    mars_kl_weight: float = 0.1
    """KL weight of every MARS model (--policy.kl_weight; MarsConfig's default is 0.5). 0.1 since
    2026-12-23: its decoder puts the grasp of an encoded scripted plan 0.6 cm from the plan's
    (1.5 cm at 0.5, the test pile; 2.2 against 3.3 cm on the unseen family packed), and the
    policy trained on it grasped +0.028 GSR above the one on 0.5 over 14 paired scene sets
    (11 ahead, 3 behind; training seed 0, docs/models.md)."""
    mars_analysis: bool = True
    """Analyse every MARS model on the held-out episodes (reconstruction error, latent
    smoothness, t-SNE; the report's ablation table)."""
    td3bc_steps: int = 2000
    """Training steps of each TD3-BC policy (grasp-mars-train's default is 3000). 2000 since the
    any-interval recipe, to fit 2 h. The headline's 2000-step checkpoints grasped as its
    3000-step policies on the same scenes (training seeds 0-2, U{1..16}, 0.917 against 0.906)."""
    alpha: float = 2.5
    """TD3-BC's alpha for every policy."""
    seeds: list[int] = field(default_factory=lambda: [0, 1, 2])
    """Training seeds (MARS and TD3-BC); tables give mean and std over them."""
    variants: list[str] = field(default_factory=lambda: ["mars", "fixed_wrist"])
    """MARS latent spaces to train MARS-TD3-BC on (mars, no_v, no_dynamics, plain_vae,
    fixed_wrist = the paper's 3-d hand). make reproduce runs MARS and the paper's hand to fit
    2 h; make reproduce-full adds the three ablations."""
    baselines: list[str] = field(default_factory=lambda: ["multistep_td3bc"])
    """TD3-BC baselines (td3bc, multistep_td3bc, dense_td3bc, frameskip_td3bc). make reproduce
    runs multistep TD3-BC (with the headline's selection too) to fit 2 h; make reproduce-full
    adds the single-step three."""
    random_rows: bool = False
    """Also evaluate the random policies (the floor, and the policy that recorded the data) on
    the pile and packed layouts. Off in make reproduce to fit 2 h (each of their rounds runs to
    the time limit, 8 evaluations cost about 14 min); on in make reproduce-full."""
    pick: str = "mix"
    """The recording policy's picks (RandomConfig.pick), mix (uniform_fraction uniform picks,
    the rest depth picks with pick_jitter_m, so the data holds misses near and far from
    objects) | depth (the paper-faithful pipeline's, a depth pick every time) | uniform."""
    uniform_fraction: float = 0.3
    """The share of uniform picks (pick=mix only)."""
    pick_jitter_m: float = 0.01
    """Std of the xy jitter of the depth picks."""
    critic: str = "grasp_map"
    """Critic of the sequence policies (every MARS-TD3-BC and multistep TD3-BC), grasp_map (the
    value map of the heightmap turned to the grasp's yaw, read at the decoded grasp) | mlp
    (sfujim's MLP over the state and the action, the paper's)."""
    grasp_map_global: str = "none"
    """With critic grasp_map, its global term (--policy.grasp_map_global), none (the grasp's
    value alone) | state | state_action (sfujim's MLP beside the map; held-out grasp-value AUC
    0.60 against 0.91 with none, the same GSR, on the 2026-12-23 dataset, docs/models.md)."""
    grasp_map_channels: int = 8
    """With critic grasp_map, the channels of its fcn trunk (--policy.grasp_map_channels;
    TD3BCConfig's default is 16). 8 since 2026-12-24: paired on 21 scene sets (training seeds 0
    and 1, the 7 splits, evaluation seeds 0 and 1 for seed 0's) the policies trained with 8
    grasped as those with 16 (GSR -0.002 on average, 10 sets ahead, 8 behind; DR -0.007); they
    decide in 14.0 ms against 17.0 (make bench, the same run) and train 1.4 times as fast
    (docs/models.md)."""
    discount: float = 0.0
    """gamma of the sequence policies, per interaction (0 = each interaction's own reward, a
    grasp's value is its outcome; 0.99 = the paper's, across the round)."""
    candidates: int = 64
    """MARS-TD3-BC (every latent space) acts by ranking the actor's latent and this many prior
    latents with the critic (0 = the actor alone). 64 again since 2026-12-18: on the
    any-interval recipe's policies, paired on 12 scene sets (3 training seeds; the protocol,
    packed and U{1..16}, and 3 more scene sets), 64 grasped above 32 on 10 of them (docs/
    benchmarks.md). 32 from 2026-12-17 to 2026-12-18 (the fixed-protocol recipe's policy: 0.925
    with 32 against 0.891 with 64 on 3 scene sets)."""
    refine_iters: int = 3
    """Cross-entropy rounds over the critic after the candidates (--policy.refine_iters)."""
    map_proposals: int = 8
    """The sequence policies also rank this many proposals at the best grasps of the critic's
    value maps, each the scripted grasp sequence to it in the policy's action space
    (--policy.map_proposals; the grasp_map critic; 0 = none). 8 since 2026-12-23: paired on the
    same scenes, seed 0, 64 candidates + 3 rounds, with the failure memory, it grasped 0.933
    against 0.878 packed, 0.927 against 0.788 packed under U{1..16}, 0.977 against 0.944 on the
    pile (docs/models.md)."""
    failure_memory: bool = True
    """The sequence policies rank the candidates that grasp within 3 cm of a failed grasp of the
    round behind the others (--policy.failure_memory), as the oracle and the heightmap rule try
    other objects before one they failed on."""
    flip_average: bool = False
    """Rank the candidates by each heightmap crop's value averaged over its four mirror images
    (--policy.flip_average; grasp-map critic only)."""
    paper_row: bool = False
    """Also train and evaluate the paper-faithful MARS-TD3-BC on the same data and MARS (MLP
    critic, gamma 0.99, the actor alone; row mars_td3bc_paper). Off since the any-interval
    recipe, to fit 2 h: under the fixed protocol it grasped 0.196 (3 training seeds), the
    actor-alone row shows what it shares with it."""
    packed: bool = True
    """Also evaluate MARS-TD3-BC, the oracle, the heightmap rule and the random policies on the
    packed layout (under every eval_intervals, as the pile)."""
    unseen: bool = True
    """Also evaluate MARS-TD3-BC, the oracle and the heightmap rule on the unseen family
    (--scene.objects=unseen, a kind of shape no training set holds): the pile, and the packed
    layout with packed, under every eval_intervals (rows NAME_unseen, NAME_unseen_packed)."""
    grasp_features: bool = False
    """Also train MARS-TD3-BC (full MARS) with --policy.grasp_features=true, a critic that sees
    the encoder's features under the grasp point (rows mars_td3bc_gf, and _gf_cK)."""
    rounds: int = 15
    """Evaluation rounds per policy (the protocol's 15)."""
    eval_seed: int = 0
    """Seed of the evaluation rounds (the first training seed's, with eval_scenes=per_seed)."""
    eval_scenes: str = "per_seed"
    """per_seed (the policies of the j-th training seed are evaluated on evaluation seed
    eval_seed + j, and the scripted policies on each of those, so every method meets the same
    scenes and a mean pools 15 x seeds scenes) | shared (every policy on eval_seed, 15 scenes)."""
    rerun: bool = True
    """Write Rerun replays of the first training seed's evaluation rounds."""
    lerobot_train: bool = True
    """Also train the headline's MARS-TD3-BC with lerobot-train (lerobot's own command, on the
    dataset's chunk view, the first training seed's MARS model and the headline's settings) and
    evaluate it on that seed's scenes: row mars_td3bc_lerobot, checked against the headline's
    first seed on the same scenes (about 13 min on 2 cores)."""
    lerobot_baselines: list[str] = field(default_factory=list)
    """lerobot's own chunking policies, trained by lerobot-train on the dataset exported for
    them and evaluated on the scenes of the comparison seeds (act_all, ACT on every interaction |
    act_successes, ACT on the interactions that grasped, make reproduce-full's |
    diffusion_successes, Diffusion Policy on those | act_successes_heightmap, ACT on those,
    seeing the top-down heightmap instead of the depth image; [] for none, make reproduce's to
    fit 2 h)."""
    act_steps: int = 1000
    """lerobot-train steps of each ACT (16 M parameters, about 1.9 steps a second at batch 32
    on 2 CPU cores)."""
    diffusion_steps: int = 2000
    """lerobot-train steps of Diffusion Policy (28 M parameters, about 1.45 steps a second at
    batch 32 on 2 CPU cores)."""
    lerobot_batch_size: int = 32
    """lerobot-train batch size of every lerobot baseline."""
    lerobot_seed: int = 0
    """lerobot-train seed of every lerobot baseline (one training seed, evaluated on the scenes
    of every training seed, so its rows pool the same scenes as the others; std over those)."""


def _one_of(name: str, values: list, allowed) -> None:
    bad = [v for v in values if v not in allowed]
    if bad:
        raise UserError(f"{name} must be among {list(allowed)}, got {values}")


def check(cfg: PipelineConfig) -> None:
    """UserError on settings no stage could run (before any folder is made)."""
    cfg.validate_runner()
    if cfg.dataset_rounds < 2 or min(cfg.rounds, cfg.study_rounds) < 1 or not cfg.seeds:
        raise UserError(
            "dataset_rounds >= 2, rounds and study_rounds >= 1 and at least one seed are needed"
        )
    if len(set(cfg.seeds)) != len(cfg.seeds):
        raise UserError(f"seeds must differ, got {cfg.seeds}")
    if not cfg.variants:
        raise UserError(f"variants must be among {list(VARIANTS)}, got {cfg.variants}")
    _one_of("variants", cfg.variants, VARIANTS)
    _one_of("baselines", cfg.baselines, BASELINES)
    if cfg.grasp_map_global not in GRASP_MAP_GLOBAL:
        choices = list(GRASP_MAP_GLOBAL)
        raise UserError(f"grasp_map_global must be one of {choices}, got {cfg.grasp_map_global!r}")
    if not 1 <= cfg.grasp_map_channels <= 256:
        raise UserError(f"grasp_map_channels must be in 1..256, got {cfg.grasp_map_channels}")
    if not cfg.mars_kl_weight > 0:
        raise UserError(f"mars_kl_weight must be > 0, got {cfg.mars_kl_weight}")
    if cfg.mars_encoder_states not in ENCODER_STATES:
        raise UserError("mars_encoder_states must be sequence | endpoints | start")
    if cfg.critic not in CRITICS:
        raise UserError(f"critic must be one of {list(CRITICS)}, got {cfg.critic!r}")
    if not 0.0 <= cfg.discount <= 1.0:
        raise UserError(f"discount must be in [0, 1], got {cfg.discount}")
    if cfg.eval_scenes not in EVAL_SCENES:
        raise UserError(f"eval_scenes must be one of {list(EVAL_SCENES)}, got {cfg.eval_scenes!r}")
    if cfg.candidates < 0 or cfg.refine_iters < 0:
        raise UserError("candidates and refine_iters must be >= 0")
    if cfg.map_proposals < 0:
        raise UserError(f"map_proposals must be >= 0, got {cfg.map_proposals}")
    if cfg.map_proposals and cfg.critic != "grasp_map":
        raise UserError("map_proposals needs the grasp_map critic")
    if cfg.refine_iters > 0 and cfg.candidates == 0 and cfg.map_proposals == 0:
        raise UserError("refine_iters needs candidates > 0 or map_proposals > 0")
    if cfg.flip_average and (cfg.candidates == 0 or cfg.critic != "grasp_map"):
        raise UserError("flip_average needs candidates > 0 and the grasp_map critic")
    bad = [b for b in cfg.lerobot_baselines if b not in LEROBOT_BASELINES]
    if bad:
        raise UserError(f"lerobot_baselines must be among {list(LEROBOT_BASELINES)}, got {bad}")
    if min(cfg.act_steps, cfg.diffusion_steps, cfg.lerobot_batch_size) < 1:
        raise UserError("act_steps, diffusion_steps and lerobot_batch_size must be >= 1")
    try:
        RandomPolicy(recording_policy(cfg))
        IntervalConfig(mix=list(cfg.dataset_intervals)).validate()
        for name in [*cfg.eval_intervals, *cfg.interval_study, *cfg.oracle_intervals]:
            IntervalConfig.parse(name)
    except ValueError as e:
        raise UserError(str(e)) from None
    if not cfg.dataset_intervals:
        raise UserError("dataset_intervals needs at least one interval (fixed16: the protocol's)")
    if not 1 <= cfg.comparison_seeds <= len(cfg.seeds):
        raise UserError(f"comparison_seeds must be in 1..{len(cfg.seeds)} (the seeds given)")
    _one_of("study_rows", cfg.study_rows, STUDY_METHODS)
    if any(d < 1 for d in cfg.latent_dims):
        raise UserError(f"latent_dims must be >= 1, got {cfg.latent_dims}")


def eval_seeds(cfg: PipelineConfig) -> dict[int, int]:
    """Training seed -> the evaluation seed of its policies (``eval_scenes``)."""
    if cfg.eval_scenes == "shared":
        return {seed: cfg.eval_seed for seed in cfg.seeds}
    return {seed: cfg.eval_seed + j for j, seed in enumerate(cfg.seeds)}


def selection(cfg: PipelineConfig) -> tuple[dict, str]:
    """The run's selection (SELECT rows' acting flags) and its suffix of an evaluation's name."""
    fields: dict = {"candidates": cfg.candidates, "refine_iters": cfg.refine_iters}
    selecting = cfg.candidates or cfg.map_proposals
    suffix = f"_c{cfg.candidates}_r{cfg.refine_iters}" if selecting else ""
    if cfg.flip_average and cfg.candidates:
        fields["flip_average"] = True
        suffix += "_flip"
    if cfg.map_proposals:
        fields["map_proposals"] = cfg.map_proposals
        suffix += f"_m{cfg.map_proposals}"
    if cfg.failure_memory and selecting:
        fields["failure_memory"] = True
        suffix += "_mem"
    return fields, suffix


class _Pipeline:
    """One run of :func:`run_stages`: the shared stages' folders, the scenes, the timings."""

    def __init__(self, cfg: PipelineConfig, timings: Timings):
        self.cfg, self.timings = cfg, timings
        self.root = Path(cfg.output_dir)
        self.scenes = eval_seeds(cfg)
        self.rows = selected(cfg)
        self.comparison = set(cfg.seeds[: cfg.comparison_seeds])
        self.folders: dict[tuple[str, int], Path] = {}
        """(row, training seed) -> its trained folder, for the studies."""

    def trains(self, method: str, seed: int) -> bool:
        """Whether trained row ``method`` runs training seed ``seed`` (the headline every seed,
        the others the comparison seeds)."""
        return method == HEADLINE or seed in self.comparison

    def timed(self, name: str, fn, *args, **kwargs):
        t0 = time.perf_counter()
        out = fn(*args, **kwargs)
        self.timings.add(name, time.perf_counter() - t0)
        return out

    def shared_stages(self) -> Runs:
        cfg = self.cfg
        data = self.timed("dataset", dataset_stage, self.root, cfg.dataset_rounds,
                          cfg.dataset_seed, cfg, recording_policy(cfg),
                          cfg.dataset_intervals)  # fmt: skip
        stages = self.timed("encoder", encoder_stage, self.root, data, cfg.encoder_steps,
                            cfg.encoder_seed)  # fmt: skip
        self.runs = Runs(data, *stages)
        return self.runs

    def evaluate(self, method: str, seed, spec: PolicySpec, ident: str, rerun: bool,
                 layout: str = "pile", eval_seed: int | None = None,
                 interval: str = PROTOCOL, rounds: int | None = None,
                 objects: str = "test") -> None:  # fmt: skip
        """``spec`` on the protocol's rounds (``rounds``, the run's by default), recorded as
        row ``method`` (NAME_packed on the packed layout, NAME_unseen on the unseen family,
        NAME@INTERVAL under another interval than the protocol's) of training seed ``seed``
        (None: scripted)."""
        es = self.scenes[seed] if eval_seed is None else eval_seed
        name = at(split_row(method, layout, objects), interval)
        iv = None if interval == PROTOCOL else IntervalConfig.parse(interval)
        e = eval_stage(self.root, name, spec, ident, rounds or self.cfg.rounds, es, rerun,
                       self.timings, layout, self.cfg, iv, objects)  # fmt: skip
        self.runs.evals.append({"method": name, "seed": seed, "dir": spec.path, "eval": str(e)})

    def intervals(self, layout: str = "pile", method: str = "", objects: str = "test") -> list:
        """The intervals row ``method`` is evaluated under on ``layout`` with ``objects``: the
        run's eval_intervals; the oracle's pile of test objects also oracle_intervals."""
        extra = [
            i for i in self.cfg.oracle_intervals
            if method == "oracle" and (layout, objects) == ("pile", "test")
        ]  # fmt: skip
        return list(dict.fromkeys([PROTOCOL, *self.cfg.eval_intervals, *extra]))

    def splits(self, method: str) -> list[tuple[str, str]]:
        """Where row ``method`` is evaluated: (layout, objects) of :data:`SPLITS` its row's
        packed and unseen flags and the run's allow."""
        r, cfg = METHODS[method], self.cfg
        return [
            (layout, objects)
            for layout, objects in SPLITS
            if (layout == "pile" or (cfg.packed and r.packed))
            and (objects == "test" or (cfg.unseen and r.unseen))
        ]

    def every_scene(self, method: str, seed, spec: PolicySpec, ident: str, layout="pile"):
        """A row without training seeds of its own, under every interval, on the scenes of every
        training seed it meets: the comparison seeds', and the oracle under every interval but
        the protocol's (the ceiling of the intermittent goal) every seed's. Replays of the
        first only."""
        for layout, objects in self.splits(method):
            for interval in self.intervals(layout, method, objects):
                every = method == "oracle" and interval != PROTOCOL
                seeds = self.scenes if every else self.comparison
                scenes = sorted({self.scenes[s] for s in seeds})
                for j, es in enumerate(scenes):
                    rerun = self.cfg.rerun and j == 0 and (layout, objects) == ("pile", "test")
                    self.evaluate(method, seed, spec, ident, rerun, layout, es, interval,
                                  objects=objects)  # fmt: skip

    def scripted(self) -> None:
        for m in self.rows:
            if METHODS[m].kind == SCRIPTED:
                self.every_scene(m, None, *self.scripted_spec(m))

    def scripted_spec(self, m: str) -> tuple[PolicySpec, str]:
        spec, ident = PolicySpec(type=METHODS[m].policy), m
        if m == "random":
            spec.random = copy.deepcopy(DEPTH_PICK)
        elif m == "random_data":
            spec.random = recording_policy(self.cfg)
            ident = f"random_{key(p=asdict(spec.random))}"
        return spec, ident

    def mars(self, variant: str, seed: int, extra: dict | None = None) -> Path:
        """MARS on latent space ``variant`` (and its analysis), trained for ``seed``; ``extra``:
        config fields of a study (no analysis, not in the ablation table)."""
        cfg, encoded = self.cfg, self.runs.encoded
        kl = {} if cfg.mars_kl_weight == MarsConfig.kl_weight else {"kl_weight": cfg.mars_kl_weight}
        fields = {
            "encoder_states": cfg.mars_encoder_states,
            **kl,
            **recipe(cfg.any_interval, "mars"),
            **VARIANTS[variant],
            **(extra or {}),
        }
        k = key(d=encoded.name, steps=cfg.mars_steps, seed=seed, f=fields)
        m = self.root / f"mars_{variant}_{k}"
        tcfg = self.train_config("mars", seed, cfg.mars_steps, fields)
        train_stage(m, tcfg, self.timings, "mars")
        if extra:
            return m
        a = self.root / f"analysis_{m.name}" if cfg.mars_analysis else None
        if a is not None and not done(a, "mars_analysis.json"):
            fresh(a)
            spec = DatasetSpec(root=str(encoded))
            acfg = AnalyzeMarsConfig(
                policy=PolicyPath(path=str(m)), dataset=spec, output_dir=str(a)
            )
            self.timed("mars_analysis", analyze_mars, acfg)
        self.runs.mars_runs.append(
            {"variant": variant, "seed": seed, "dir": str(m), "analysis": str(a) if a else None}
        )
        return m

    def train_config(self, kind: str, seed: int, steps: int, fields: dict) -> TrainConfig:
        if kind != "mars":
            fields = {**fields, "alpha": self.cfg.alpha}
        return TrainConfig(
            dataset=DatasetSpec(root=str(self.runs.encoded)),
            policy=policy_config(kind, **fields),
            steps=steps,
            seed=seed,
            save_every=1000,
        )

    def td3bc_folder(self, method: str, seed: int, source: Path) -> tuple[Path, TrainConfig]:
        """The training folder and config of TD3-BC row ``method`` on ``source`` (its MARS
        model, or the encoded dataset). The folder names are those of earlier runs, so their
        caches stay valid: a MARS row's critic settings under ``f``, a baseline's spread, the
        any-interval recipe's fields under ``x``."""
        cfg, r = self.cfg, METHODS[method]
        seq = {**CRITICS[cfg.critic], "discount": cfg.discount} if r.critic == RUN_CRITIC else {}
        if seq.get("grasp_map") and cfg.grasp_map_global != TD3BCConfig.grasp_map_global:
            seq["grasp_map_global"] = cfg.grasp_map_global  # (the default's folders keep names)
        if seq.get("grasp_map") and cfg.grasp_map_channels != TD3BCConfig.grasp_map_channels:
            seq["grasp_map_channels"] = cfg.grasp_map_channels
        common = {"u": source.name, "steps": cfg.td3bc_steps, "seed": seed, "a": cfg.alpha}
        rec = recipe(cfg.any_interval, r.policy)
        if rec:
            common["x"] = rec
        fields = {**seq, **r.train, **rec}
        if r.kind == MARS:
            fields["mars_path"] = str(source)
            k = key(**common, **({"f": seq} if seq else {}))
        else:
            k = key(**common, **seq)
        out = self.root / f"{r.folder or method}_{k}"
        return out, self.train_config(r.policy, seed, cfg.td3bc_steps, fields)

    def acting(self, method: str, out: Path, name: str = "") -> tuple[PolicySpec, str]:
        """How row ``method`` acts with folder ``out``: its policy spec and evaluation ident
        (from ``name``, the training folder's, default ``out``'s)."""
        acting, name = METHODS[method].acting, name or out.name
        if acting == SELECT:
            fields, suffix = selection(self.cfg)
            return PolicySpec(path=str(out), **fields), name + suffix
        if acting == ACTOR:
            spec = PolicySpec(path=str(out), candidates=0, refine_iters=0, map_proposals=0)
            return spec, f"{name}_c0"
        return PolicySpec(path=str(out)), name

    def trained(self, method: str, seed: int, source: Path) -> None:
        """Train row ``method`` on ``source`` (with grasp-mars-train, or lerobot-train on the
        chunk view) and evaluate it under every interval, then the rows that reuse its folder,
        then those of them evaluated on the packed layout too."""
        out, tcfg = self.td3bc_folder(method, seed, source)
        name = out.name
        if METHODS[method].trainer == LEROBOT_TRAIN:
            view = lerobot_stages.view_stage(self.root, self.runs.encoded, tcfg.policy.segments,
                                             self.timings)  # fmt: skip
            out = lerobot_stages.grasp_mars_train_stage(out, view, tcfg, self.timings)
        else:
            train_stage(out, tcfg, self.timings, "td3bc")
        self.folders[method, seed] = out
        group = [method, *(m for m in self.rows if METHODS[m].reuses == method)]
        group = [m for m in group if self.trains(m, seed)]
        first = self.cfg.rerun and seed == self.cfg.seeds[0]
        for layout, objects in SPLITS:
            for interval in self.intervals(layout, objects=objects):
                for m in (m for m in group if (layout, objects) in self.splits(m)):
                    spec, ident = self.acting(m, out, name)
                    rerun = first and METHODS[m].acting != ACTOR and layout == "pile"
                    rerun = rerun and objects == "test" and not METHODS[m].trainer
                    self.evaluate(m, seed, spec, ident, rerun, layout, interval=interval,
                                  objects=objects)  # fmt: skip

    def interval_study(self) -> None:
        """The first training seed's oracle, MARS-TD3-BC and multistep TD3-BC under each of
        ``interval_study`` not already evaluated (App. C.5)."""
        seed = self.cfg.seeds[0]
        for interval in self.cfg.interval_study:
            for m in (m for m in STUDY_METHODS if m in self.cfg.study_rows):
                if interval in self.intervals(method=m):  # a row of the tables already
                    continue
                n = self.cfg.study_rounds
                if m == "oracle" and m in self.rows:
                    spec, ident = self.scripted_spec(m)
                    self.evaluate(m, None, spec, ident, False, eval_seed=self.scenes[seed],
                                  interval=interval, rounds=n)  # fmt: skip
                elif (m, seed) in self.folders:
                    spec, ident = self.acting(m, self.folders[m, seed])
                    self.evaluate(m, seed, spec, ident, False, interval=interval, rounds=n)

    def latent_study(self) -> None:
        """MARS-TD3-BC of the first training seed on MARS latent spaces of ``latent_dims``
        dimensions, under the first of ``eval_intervals`` (App. C.6); the headline's own size is
        the headline's row."""
        cfg, seed = self.cfg, self.cfg.seeds[0]
        if HEADLINE not in self.rows:
            return
        interval = (cfg.eval_intervals or [PROTOCOL])[0]
        for d in cfg.latent_dims:
            if d == MarsConfig.latent_dim:
                continue
            m = self.mars("mars", seed, {"latent_dim": d})
            out, tcfg = self.td3bc_folder(HEADLINE, seed, m)
            train_stage(out, tcfg, self.timings, "td3bc")
            spec, ident = self.acting(HEADLINE, out)
            self.evaluate(LATENT_ROW.format(d), seed, spec, ident, False, interval=interval,
                          rounds=cfg.study_rounds)  # fmt: skip

    def lerobot(self, method: str, exports: dict) -> None:
        cfg, r = self.cfg, METHODS[method]
        if (r.episodes, r.image) not in exports:
            e = lerobot_stages.export_stage(self.root, self.runs.data_dir, r.episodes,
                                            self.timings, r.image)  # fmt: skip
            exports[r.episodes, r.image] = e
            self.runs.exports.append(str(e))
        steps = cfg.act_steps if r.policy == "act" else cfg.diffusion_steps
        folder = lerobot_stages.train_stage(self.root, method, exports[r.episodes, r.image],
                                            steps, cfg.lerobot_batch_size, cfg.lerobot_seed,
                                            self.timings)  # fmt: skip
        spec = PolicySpec(path=str(folder))
        self.every_scene(method, cfg.lerobot_seed, spec, folder.parents[2].name)


def run_stages(cfg: PipelineConfig, timings: Timings) -> Runs:
    """Every stage of ``cfg`` into ``cfg.output_dir`` (each cached): the dataset, the encoder,
    the scripted rows, then seed by seed each MARS latent space and the rows that act in it,
    the baselines (the comparison seeds), the two studies (the first seed), and lerobot's rows
    last (so a partial run has whole seeds). Returns the folders, for the report (or the
    demo's comparison)."""
    Path(cfg.output_dir).mkdir(parents=True, exist_ok=True)
    p = _Pipeline(cfg, timings)
    runs = p.shared_stages()
    p.scripted()
    for seed in cfg.seeds:
        for variant in cfg.variants:
            acting = [
                m
                for m in p.rows
                if METHODS[m].kind == MARS and METHODS[m].latent == variant
                and not METHODS[m].reuses and p.trains(m, seed)
            ]  # fmt: skip
            if not acting:
                continue
            m = p.mars(variant, seed)
            for method in acting:
                p.trained(method, seed, m)
        for method in (m for m in p.rows if METHODS[m].kind == BASELINE):
            if p.trains(method, seed) and not METHODS[method].reuses:
                p.trained(method, seed, runs.encoded)
    p.interval_study()
    p.latent_study()
    exports: dict = {}
    for method in cfg.lerobot_baselines:
        p.lerobot(method, exports)
    return runs
