"""``grasp-mars-reproduce`` (``make reproduce``): the paper's grasping comparison, end to end.

1. a random-policy dataset (depth-pixel picks, training objects) of ``dataset_rounds`` rounds;
2. the depth encoder, the encoded dataset and the encoder probe;
3. for every training seed: MARS and its three ablations (no v, no dynamics, plain c-VAE),
   each analysed on the held-out episodes (reconstruction error, latent smoothness, t-SNE);
4. for every training seed: MARS-TD3-BC on each of those four latent spaces, and the vanilla,
   multistep, dense-observation and frameskip TD3-BC baselines;
5. every policy evaluated on the 15-round test protocol, plus the oracle (ceiling) and the
   random depth-pick policy (floor);
5b. lerobot's own ACT (on every interaction, and on the successful ones) and Diffusion Policy
   (successful ones), trained by ``lerobot-train`` on the dataset exported for it, one training
   seed, evaluated on every evaluation seed (:mod:`grasp_mars.experiments.lerobot_stages`);
6. ``results_dir``: REPORT.md, summary.json, the figures, and the seed-0 encoder, MARS and
   MARS-TD3-BC under ``pretrained/``.

Every stage is cached by its settings in ``output_dir`` (:mod:`grasp_mars.experiments.stages`),
so an interrupted run resumes where it stopped, and a changed flag reruns only what depends on it.
Steps 1-5 are :func:`run_stages`, which ``grasp-mars-demo`` runs too, as this command's small
preset (:mod:`grasp_mars.experiments.demo`); step 6 is :mod:`grasp_mars.experiments.report`.
"""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

from grasp_mars.analysis.mars_analysis import AnalyzeMarsConfig, PolicyPath, analyze_mars
from grasp_mars.data.loading import DatasetSpec
from grasp_mars.experiments.lerobot_stages import LEROBOT_BASELINES, check_baselines
from grasp_mars.experiments.lerobot_stages import export_stage as lerobot_export_stage
from grasp_mars.experiments.lerobot_stages import train_stage as lerobot_train_stage
from grasp_mars.experiments.report import write_report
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
    train_stage,
)
from grasp_mars.io import UserError
from grasp_mars.policies.factory import BASELINES, PolicySpec
from grasp_mars.policies.mars.configuration_mars import ENCODER_STATES, MarsConfig
from grasp_mars.policies.scripted import RandomConfig, RandomPolicy
from grasp_mars.rollout.runner import RunnerConfig, runner_session
from grasp_mars.training.encoder import TrainEncoderConfig
from grasp_mars.training.train import DEFAULT_STEPS, TrainConfig

CRITICS: dict[str, dict] = {"grasp_map": {"grasp_map": True}, "mlp": {}}
"""The sequence policies' critic: TD3BCConfig fields."""

VARIANTS: dict[str, dict] = {
    "mars": {},
    "no_v": {"use_scale": False},
    "no_dynamics": {"use_dynamics": False},
    "plain_vae": {"use_scale": False, "use_dynamics": False},
}
"""MARS and its ablations: MarsConfig fields that differ from MARS's."""

EVAL_SCENES = ("per_seed", "shared")
"""How the training seeds' policies meet evaluation scenes (``ReproduceConfig.eval_scenes``)."""

REPORT_LEROBOT = ("act_all", "act_successes", "diffusion_successes")
"""The lerobot baselines the report trains by default (``ReproduceConfig.lerobot_baselines``)."""

SEQUENCE = ("multistep_td3bc",)
"""Baselines whose actions are whole sequences: they get the sequence policies' critic."""


@dataclass
class ReproduceConfig(RunnerConfig):
    """Reproduce the MARS paper's grasping comparison: every method, several seeds, a report
    (--workers, --backend, --ray.*: where the dataset's and every evaluation's rounds run, one
    Ray session for every stage; no result depends on them)."""

    workers: int = 2
    """Workers for the dataset's rounds and for every evaluation's rounds (local processes, or
    Ray workers with --backend=ray)."""

    output_dir: str = "outputs/reproduce"
    """Folder of every stage's results (one subfolder per stage and settings; reused)."""
    results_dir: str = "results"
    """Where REPORT.md, summary.json, the figures and pretrained/ are written."""
    overwrite_results: bool = False
    """Replace an existing results_dir/REPORT.md (and what the report writes next to it)."""
    dataset_rounds: int = 400
    """Rounds of the random-policy dataset (about 2.4 s each with 2 workers on 2 cores)."""
    dataset_seed: int = 0
    """Generation seed of the dataset (evaluation scenes never repeat generated ones)."""
    encoder_steps: int = TrainEncoderConfig.steps
    """Training steps of the depth encoder (grasp-mars-train-encoder's default)."""
    mars_steps: int = DEFAULT_STEPS["mars"]
    """Training steps of each MARS model (grasp-mars-train's default for mars)."""
    mars_encoder_states: str = MarsConfig.encoder_states
    """MARS's encoder condition (MarsConfig's default), sequence (s_t..s_t+c, the paper's) |
    endpoints | start (s_t only; smaller, 4x faster, and the lowest held-out reconstruction
    error on our data)."""
    td3bc_steps: int = DEFAULT_STEPS["mars_td3bc"]
    """Training steps of each TD3-BC policy (grasp-mars-train's default for the TD3-BC family,
    the interaction-level critics diverge later)."""
    alpha: float = 2.5
    """TD3-BC's alpha for every policy."""
    seeds: list[int] = field(default_factory=lambda: [0, 1, 2])
    """Training seeds (MARS and TD3-BC); tables give mean and std over them."""
    variants: list[str] = field(default_factory=lambda: list(VARIANTS))
    """MARS latent spaces to train MARS-TD3-BC on (mars, no_v, no_dynamics, plain_vae)."""
    baselines: list[str] = field(default_factory=lambda: list(BASELINES))
    """TD3-BC baselines (td3bc, multistep_td3bc, dense_td3bc, frameskip_td3bc)."""
    pick: str = "mix"
    """The recording policy's picks (RandomConfig.pick), mix (uniform_fraction uniform picks,
    the rest depth picks with pick_jitter_m, so the data holds misses near and far from
    objects) | depth (the paper-faithful pipeline's, a depth pick every time) | uniform."""
    uniform_fraction: float = 0.3
    """The share of uniform picks (pick=mix only)."""
    pick_jitter_m: float = 0.01
    """Std of the xy jitter of the depth picks."""
    critic: str = "grasp_map"
    """Critic of the sequence policies (every MARS-TD3-BC and multistep TD3-BC), grasp_map (a
    CNN on the heightmap crop at the decoded grasp point, plus sfujim's MLP) | mlp (sfujim's
    MLP over the state and the action, the paper's)."""
    discount: float = 0.0
    """gamma of the sequence policies, per interaction (0 = each interaction's own reward, a
    grasp's value is its outcome; 0.99 = the paper's, across the round)."""
    candidates: int = 32
    """MARS-TD3-BC (every latent space) acts by ranking the actor's latent and this many prior
    latents with the critic (0 = the actor alone). 32 since 2026-12-17: on eval seeds 0-2 the
    shipped policy grasps 0.925 with 32 against 0.891 with 64, in 0.67 of the decision time."""
    refine_iters: int = 3
    """Cross-entropy rounds over the critic after the candidates (--policy.refine_iters)."""
    flip_average: bool = False
    """Rank the candidates by each heightmap crop's value averaged over its four mirror images
    (--policy.flip_average; grasp-map critic only)."""
    paper_row: bool = True
    """Also train and evaluate the paper-faithful MARS-TD3-BC on the same data and MARS (MLP
    critic, gamma 0.99, the actor alone; row mars_td3bc_paper)."""
    packed: bool = True
    """Also evaluate MARS-TD3-BC, the oracle and the random policies on the packed layout."""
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
    lerobot_baselines: list[str] = field(default_factory=lambda: list(REPORT_LEROBOT))
    """lerobot's own chunking policies, trained by lerobot-train on the dataset exported for
    them and evaluated on every evaluation seed (act_all, ACT on every interaction |
    act_successes, ACT on the interactions that grasped | diffusion_successes, Diffusion Policy
    on those | act_successes_heightmap, ACT on those, seeing the top-down heightmap instead of
    the depth image; [] for none)."""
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


def check(cfg: ReproduceConfig) -> None:
    """UserError on settings no stage could run (before any folder is made)."""
    cfg.validate_runner()
    if cfg.dataset_rounds < 2 or cfg.rounds < 1 or not cfg.seeds:
        raise UserError("dataset_rounds >= 2, rounds >= 1 and at least one seed are needed")
    if len(set(cfg.seeds)) != len(cfg.seeds):
        raise UserError(f"seeds must differ, got {cfg.seeds}")
    bad = [v for v in cfg.variants if v not in VARIANTS]
    if bad or not cfg.variants:
        raise UserError(f"variants must be among {list(VARIANTS)}, got {cfg.variants}")
    bad = [b for b in cfg.baselines if b not in BASELINES]
    if bad:
        raise UserError(f"baselines must be among {list(BASELINES)}, got {cfg.baselines}")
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
    if cfg.refine_iters > 0 and cfg.candidates == 0:
        raise UserError("refine_iters needs candidates > 0")
    if cfg.flip_average and (cfg.candidates == 0 or cfg.critic != "grasp_map"):
        raise UserError("flip_average needs candidates > 0 and the grasp_map critic")
    check_baselines(cfg.lerobot_baselines)
    if min(cfg.act_steps, cfg.diffusion_steps, cfg.lerobot_batch_size) < 1:
        raise UserError("act_steps, diffusion_steps and lerobot_batch_size must be >= 1")
    try:
        RandomPolicy(recording_policy(cfg))
    except ValueError as e:
        raise UserError(str(e)) from None


def eval_seeds(cfg: ReproduceConfig) -> dict[int, int]:
    """Training seed -> the evaluation seed of its policies (``eval_scenes``)."""
    if cfg.eval_scenes == "shared":
        return {seed: cfg.eval_seed for seed in cfg.seeds}
    return {seed: cfg.eval_seed + j for j, seed in enumerate(cfg.seeds)}


def recording_policy(cfg: ReproduceConfig) -> RandomConfig:
    return RandomConfig(
        pick=cfg.pick, uniform_fraction=cfg.uniform_fraction, pick_jitter_m=cfg.pick_jitter_m
    )


def run_stages(
    cfg: ReproduceConfig, timings: Timings, *, encoder_seed: int = 0, analyse: bool = True
) -> Runs:
    """Every stage of ``cfg`` into ``cfg.output_dir`` (each cached): the dataset, the encoder,
    then seed by seed the MARS variants (with their analyses when ``analyse``), MARS-TD3-BC on
    each, the baselines, and each policy's evaluation right after its training; the oracle and
    the random policy first. ``encoder_seed``: the encoder's training seed (shared by all
    training seeds). Returns the folders, for the report (or the demo's comparison)."""
    root = Path(cfg.output_dir)
    root.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    data_dir = dataset_stage(root, cfg.dataset_rounds, cfg.dataset_seed, cfg, recording_policy(cfg))
    timings.add("dataset", time.perf_counter() - t0)
    t0 = time.perf_counter()
    enc_dir, encoded, probe_dir = encoder_stage(root, data_dir, cfg.encoder_steps, encoder_seed)
    timings.add("encoder", time.perf_counter() - t0)
    runs = Runs(data_dir, enc_dir, encoded, probe_dir)

    scenes = eval_seeds(cfg)

    def evaluate_as(
        method: str,
        seed: int | None,
        spec: PolicySpec,
        ident: str,
        rerun: bool,
        layout="pile",
        eval_seed: int | None = None,
    ):
        es = scenes[seed] if eval_seed is None else eval_seed
        e = eval_stage(
            root,
            method,
            spec,
            ident,
            cfg.rounds,
            es,
            rerun,
            timings,
            layout,
            cfg,
        )
        runs.evals.append({"method": method, "seed": seed, "dir": spec.path, "eval": str(e)})

    layouts = ["pile", "packed"] if cfg.packed else ["pile"]
    scripted = {"oracle": PolicySpec(type="oracle"), "random": PolicySpec(type="random")}
    scripted["random"].random.pick = "depth"
    if recording_policy(cfg) != DEPTH_PICK:
        scripted["random_data"] = PolicySpec(type="random")
        scripted["random_data"].random = recording_policy(cfg)
    for layout in layouts:
        for name, spec in scripted.items():
            ident = name if name != "random_data" else f"random_{key(p=asdict(spec.random))}"
            suffix = "" if layout == "pile" else f"_{layout}"
            for j, es in enumerate(sorted(set(scenes.values()))):  # every training seed's scenes
                rerun = cfg.rerun and j == 0
                evaluate_as(f"{name}{suffix}", None, spec, ident, rerun, layout, es)

    selection: dict = {"candidates": cfg.candidates, "refine_iters": cfg.refine_iters}
    sel = f"_c{cfg.candidates}_r{cfg.refine_iters}" if cfg.candidates else ""
    if cfg.flip_average and cfg.candidates:
        selection["flip_average"] = True
        sel += "_flip"

    def train_and_evaluate(
        method: str, seed: int, out: Path, tcfg: TrainConfig, select: bool = False
    ) -> None:
        train_stage(out, tcfg, timings, "td3bc")
        rerun = cfg.rerun and seed == cfg.seeds[0]
        if not select:
            evaluate_as(method, seed, PolicySpec(path=str(out)), out.name, rerun)
            return
        spec = PolicySpec(path=str(out), **selection)
        evaluate_as(method, seed, spec, out.name + sel, rerun)
        if method == "mars_td3bc":
            if cfg.candidates:  # what the actor alone does
                actor = PolicySpec(path=str(out), candidates=0, refine_iters=0)
                evaluate_as("mars_td3bc_actor", seed, actor, f"{out.name}_c0", False)
            for layout in layouts[1:]:
                evaluate_as(f"{method}_{layout}", seed, spec, out.name + sel, False, layout)

    def train_cfg(kind: str, seed: int, steps: int, **fields) -> TrainConfig:
        if kind != "mars":
            fields["alpha"] = cfg.alpha
        return TrainConfig(
            dataset=DatasetSpec(root=str(encoded)),
            policy=policy_config(kind, **fields),
            steps=steps,
            seed=seed,
            save_every=1000,
        )

    for seed in cfg.seeds:  # seed by seed, so a partial run has whole seeds
        for variant in cfg.variants:
            fields = {"encoder_states": cfg.mars_encoder_states, **VARIANTS[variant]}
            k = key(d=encoded.name, steps=cfg.mars_steps, seed=seed, f=fields)
            m = root / f"mars_{variant}_{k}"
            train_stage(m, train_cfg("mars", seed, cfg.mars_steps, **fields), timings, "mars")
            a = root / f"analysis_{m.name}" if analyse else None
            if a is not None and not done(a, "mars_analysis.json"):
                fresh(a)
                t0 = time.perf_counter()
                analyze_mars(
                    AnalyzeMarsConfig(
                        policy=PolicyPath(path=str(m)),
                        dataset=DatasetSpec(root=str(encoded)),
                        output_dir=str(a),
                    )
                )
                timings.add("mars_analysis", time.perf_counter() - t0)
            runs.mars_runs.append(
                {"variant": variant, "seed": seed, "dir": str(m), "analysis": str(a) if a else None}
            )
            seq = {**CRITICS[cfg.critic], "discount": cfg.discount}
            k = key(u=m.name, steps=cfg.td3bc_steps, seed=seed, a=cfg.alpha, f=seq)
            method = "mars_td3bc" if variant == "mars" else f"mars_td3bc_{variant}"
            out = root / f"mars_td3bc_{variant}_{k}"
            tcfg = train_cfg("mars_td3bc", seed, cfg.td3bc_steps, mars_path=str(m), **seq)
            train_and_evaluate(method, seed, out, tcfg, select=True)
            kp = key(u=m.name, steps=cfg.td3bc_steps, seed=seed, a=cfg.alpha)  # MLP critic
            if cfg.paper_row and variant == "mars":
                paper = train_cfg("mars_td3bc", seed, cfg.td3bc_steps, mars_path=str(m))
                train_and_evaluate("mars_td3bc_paper", seed, root / f"mars_td3bc_mars_{kp}", paper)
            if cfg.grasp_features and variant == "mars":
                gf = train_cfg(
                    "mars_td3bc", seed, cfg.td3bc_steps, mars_path=str(m), grasp_features=True
                )
                train_and_evaluate("mars_td3bc_gf", seed, root / f"mars_td3bc_gf_{kp}", gf)
        for kind in cfg.baselines:
            seq = {**CRITICS[cfg.critic], "discount": cfg.discount} if kind in SEQUENCE else {}
            k = key(u=encoded.name, steps=cfg.td3bc_steps, seed=seed, a=cfg.alpha, **seq)
            train_and_evaluate(
                kind, seed, root / f"{kind}_{k}", train_cfg(kind, seed, cfg.td3bc_steps, **seq)
            )
    exports: dict[tuple[str, str], Path] = {}
    for name in cfg.lerobot_baselines:  # after the seeds: a partial run has the others whole
        policy, episodes, image = LEROBOT_BASELINES[name]
        if (episodes, image) not in exports:
            e = lerobot_export_stage(root, data_dir, episodes, timings, image)
            exports[episodes, image] = e
            runs.exports.append(str(e))
        steps = cfg.act_steps if policy == "act" else cfg.diffusion_steps
        folder = lerobot_train_stage(
            root, name, exports[episodes, image], steps, cfg.lerobot_batch_size, cfg.lerobot_seed,
            timings,
        )  # fmt: skip
        spec = PolicySpec(path=str(folder))
        for j, es in enumerate(sorted(set(scenes.values()))):  # every training seed's scenes
            rerun = cfg.rerun and j == 0
            evaluate_as(name, cfg.lerobot_seed, spec, folder.parents[2].name, rerun, "pile", es)
    return runs


def reproduce(cfg: ReproduceConfig) -> dict:
    check(cfg)
    report = Path(cfg.results_dir) / "REPORT.md"
    if report.exists() and not cfg.overwrite_results:
        raise UserError(
            f"{report} exists; pass --overwrite_results=true to replace it, or another "
            "--results_dir"
        )
    t_start = time.perf_counter()
    # one Ray instance for every stage, joined before any folder is made
    with runner_session(cfg):
        root = Path(cfg.output_dir)
        root.mkdir(parents=True, exist_ok=True)
        timings = Timings(root / "timings.json")
        print(
            f"grasp_mars reproduce -> {root}, report -> {cfg.results_dir}\n  "
            f"{cfg.dataset_rounds}-round dataset, seeds {cfg.seeds}, MARS variants "
            f"{cfg.variants}, baselines {cfg.baselines}, lerobot baselines "
            f"{cfg.lerobot_baselines}, "
            f"{cfg.rounds} evaluation rounds per policy"
        )
        runs = run_stages(cfg, timings)
    timings.add("last_run_total", time.perf_counter() - t_start)
    return write_report(cfg, Path(cfg.results_dir), runs, timings.values)
