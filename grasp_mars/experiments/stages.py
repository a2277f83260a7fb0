"""Cached, resumable pipeline stages shared by ``grasp-mars-demo`` and ``grasp-mars-reproduce``.

Every stage writes into a folder named after its settings (and the folders of the stages it
reads), and a stage whose folder is complete is skipped, so an interrupted run resumes where it
stopped and a changed flag only reruns what depends on it. A stage's partial folder (no
completion marker) belongs to the pipeline and is removed before the stage reruns; training
stages resume from their last checkpoint instead.
"""

from __future__ import annotations

import copy
import hashlib
import json
import shutil
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

from grasp_mars.analysis.encoder_probe import ProbeEncoderConfig, probe_encoder
from grasp_mars.apps.encode import EncodeConfig, encode
from grasp_mars.apps.evaluate import EvalConfig, evaluate
from grasp_mars.apps.generate import GenerateConfig, generate
from grasp_mars.data import features as F
from grasp_mars.data import writer
from grasp_mars.data.loading import DatasetSpec
from grasp_mars.io import write_json
from grasp_mars.perception.encoded import ENCODER_META, EncoderPath
from grasp_mars.policies.factory import PolicySpec, register_configs
from grasp_mars.policies.scripted import RandomConfig
from grasp_mars.rollout.loop import IntervalConfig
from grasp_mars.rollout.metrics import METRICS_VERSION
from grasp_mars.rollout.runner import RUNNER_FIELDS, RunnerConfig
from grasp_mars.training.encoder import ENCODER_VERSION, TrainEncoderConfig, train_encoder
from grasp_mars.training.loop import SUMMARY_FILE
from grasp_mars.training.train import TrainConfig, train


def key(**params) -> str:
    """8 hex digits naming a stage's settings."""
    return hashlib.sha256(json.dumps(params, sort_keys=True).encode()).hexdigest()[:8]


def done(out: Path, marker: str) -> bool:
    if (out / marker).exists():
        print(f"[cached] {out}")
        return True
    return False


def fresh(out: Path) -> None:
    """Remove an interrupted stage's partial folder (only the pipeline's own output)."""
    if out.exists():
        print(f"removing the interrupted stage {out}")
        shutil.rmtree(out)


@dataclass
class Runs:
    """The folders one pipeline run trained and evaluated: what the report and the demo read."""

    data_dir: Path
    enc_dir: Path
    encoded: Path
    probe_dir: Path
    mars_runs: list[dict] = field(default_factory=list)
    """One per MARS model: variant, seed, dir (its folder), analysis (its analysis folder, or
    None when not analysed)."""
    exports: list[str] = field(default_factory=list)
    """The dataset's exports for lerobot's policies (grasp-mars-export-lerobot folders)."""
    evals: list[dict] = field(default_factory=list)
    """One per evaluation, in the order run: method, seed (None: a scripted policy), dir (the
    policy folder, None: scripted), eval (the evaluation folder)."""


class Timings:
    """Wall seconds per stage; with a path, kept across runs (a cached stage adds nothing)."""

    def __init__(self, path: Path | None = None):
        self.path = path
        self.values: dict[str, float] = {}
        if path is not None and path.is_file():
            self.values = json.loads(path.read_text())

    def add(self, name: str, seconds: float) -> None:
        self.values[name] = self.values.get(name, 0.0) + seconds
        if self.path is not None:
            write_json(self.path, self.values)


def train_stage(
    out: Path, cfg: TrainConfig, timings: Timings | None = None, name: str = ""
) -> None:
    """``train(cfg)`` into ``out`` unless done; resumes a checkpointed run."""
    if done(out, SUMMARY_FILE):
        return
    t0 = time.perf_counter()
    cfg.resume = (out / "checkpoints" / "last").is_file()
    if not cfg.resume:
        fresh(out)
    cfg.output_dir = str(out)
    train(cfg)
    if timings is not None:
        timings.add(name or "train", time.perf_counter() - t0)


def policy_config(kind: str, **fields):
    """The registered config class of ``--policy.type=kind`` with ``fields`` set."""
    from grasp_mars.policies.base import GraspMarsPolicyConfig

    register_configs()
    return GraspMarsPolicyConfig.get_choice_class(kind)(**fields)


DEPTH_PICK = RandomConfig(pick="depth")
"""The recording policy of the paper-faithful pipeline (and of the datasets before the grasp
issue): a depth-pixel pick in every interaction."""


def recording_policy(cfg) -> RandomConfig:
    """The recording policy of a pipeline config's pick fields (pick, uniform_fraction,
    pick_jitter_m)."""
    return RandomConfig(
        pick=cfg.pick, uniform_fraction=cfg.uniform_fraction, pick_jitter_m=cfg.pick_jitter_m
    )


def runner_fields(runner: RunnerConfig | None) -> dict:
    """``runner``'s fields (copies), to set on a command config that runs rounds."""
    runner = runner or RunnerConfig()
    return {f: copy.deepcopy(getattr(runner, f)) for f in RUNNER_FIELDS}


def dataset_stage(
    root: Path,
    rounds: int,
    seed: int,
    runner: RunnerConfig | None = None,
    policy: RandomConfig | None = None,
    intervals: list[str] | None = None,
) -> Path:
    """A random-policy dataset of training-object pile rounds, recorded by ``policy`` (the
    depth-pixel pick by default) under ``intervals`` (one drawn per round, ``--interval.mix``;
    None or [fixed16]: the protocol's), in the dataset format ``features.FORMAT``. ``runner``
    (where its rounds run) is not part of its key: the dataset does not depend on it."""
    policy = policy or DEPTH_PICK
    settings = {} if policy == DEPTH_PICK else {"p": asdict(policy)}
    mixed = bool(intervals) and list(intervals) != ["fixed16"]
    if mixed:
        settings["i"] = list(intervals)
    data_dir = root / f"dataset_{key(r=rounds, s=seed, f=F.FORMAT, **settings)}"
    if writer.is_complete(data_dir):
        print(f"[cached] dataset {data_dir}")
        return data_dir
    gen = GenerateConfig(
        output_dir=str(data_dir),
        rounds=rounds,
        seed=seed,
        resume=data_dir.exists(),
        **runner_fields(runner),
    )
    gen.policy.random = copy.deepcopy(policy)
    if mixed:
        gen.interval.mix = list(intervals)
    generate(gen)
    return data_dir


def encoder_stage(root: Path, data_dir: Path, steps: int, seed: int) -> tuple[Path, Path, Path]:
    """Train the depth encoder, encode the dataset, probe the encoder.

    Returns (encoder folder, encoded dataset, probe folder)."""
    enc_dir = root / f"encoder_{key(d=data_dir.name, steps=steps, seed=seed, v=ENCODER_VERSION)}"
    if not done(enc_dir, SUMMARY_FILE):
        resume = (enc_dir / "checkpoints" / "last").is_file()
        if not resume:
            fresh(enc_dir)
        train_encoder(
            TrainEncoderConfig(
                dataset=DatasetSpec(root=str(data_dir)),
                output_dir=str(enc_dir),
                steps=steps,
                log_every=max(1, steps // 10),
                seed=seed,
                resume=resume,
            )
        )
    encoded = root / f"encoded_{key(d=data_dir.name, e=enc_dir.name)}"
    if not done(encoded, f"meta/{ENCODER_META}"):
        fresh(encoded)
        encode(
            EncodeConfig(
                dataset=DatasetSpec(root=str(data_dir)),
                encoder=EncoderPath(path=str(enc_dir)),
                output_dir=str(encoded),
            )
        )
    probe_dir = root / f"probe_{enc_dir.name}"
    if done(probe_dir, "probe_table.md"):
        print((probe_dir / "probe_table.md").read_text())
    else:
        fresh(probe_dir)
        probe_encoder(
            ProbeEncoderConfig(
                dataset=DatasetSpec(root=str(data_dir)),
                encoder=EncoderPath(path=str(enc_dir)),
                output_dir=str(probe_dir),
                frames="all",
                test_fraction=0.25,
            )
        )
    return enc_dir, encoded, probe_dir


def eval_stage(
    root: Path,
    name: str,
    spec: PolicySpec,
    ident: str,
    rounds: int,
    seed: int,
    rerun: bool,
    timings: Timings | None = None,
    layout: str = "pile",
    runner: RunnerConfig | None = None,
    interval: IntervalConfig | None = None,
    objects: str = "test",
) -> Path:
    """Evaluate ``spec`` on the protocol's rounds (``layout`` pile or packed; ``interval``, the
    protocol's by default; ``objects``, the test split or the unseen family) into
    ``root/eval_KEY_NAME``.

    ``ident`` names what is evaluated (a policy folder's name, or the scripted type); ``runner``
    (where its rounds run) is not part of the key: the metrics do not depend on it."""
    extra = {} if layout == "pile" else {"l": layout}
    if objects != "test":
        extra["o"] = objects
    if interval is not None:
        extra["i"] = asdict(interval)
    # the metrics' version: an evaluation cached under an older metric definition reruns
    out = root / f"eval_{key(p=ident, r=rounds, s=seed, m=METRICS_VERSION, **extra)}_{name}"
    if done(out, "eval_table.md"):
        return out
    fresh(out)
    t0 = time.perf_counter()
    cfg = EvalConfig(
        policy=spec,
        rounds=rounds,
        seed=seed,
        output_dir=str(out),
        rerun=rerun,
        **runner_fields(runner),
    )
    cfg.scene.layout = layout
    cfg.scene.objects = objects
    if interval is not None:
        cfg.interval = copy.deepcopy(interval)
    evaluate(cfg)
    if timings is not None:
        timings.add("evaluate", time.perf_counter() - t0)
    return out
