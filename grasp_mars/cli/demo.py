"""``grasp-mars-demo`` (``make demo``): the whole pipeline at a small default scale.

1. record a random-policy dataset (training objects, depth-pixel picks);
2. train the depth encoder on it, encode the dataset (``observation.state``), probe the encoder;
3. train MARS on the encoded dataset;
4. train MARS-TD3-BC and the four baselines (td3bc, multistep, dense, frameskip);
5. evaluate all of them plus the oracle (ceiling) and the random policy (floor) on pile rounds
   of test objects, each round replayed to ``.rrd``;
6. print the comparison table, the bar chart's path and the replays' folder.

``--full=true`` runs the real experiment's scale instead (300 rounds, 2,000 encoder and MARS
steps, 10,000 TD3-BC steps, 15 evaluation rounds; hours on 2 CPU cores). Every stage writes into
a folder named after its settings (and those of the stages it reads), and a stage whose folder
is complete is skipped, so an interrupted demo resumes where it stopped and a changed flag only
reruns what depends on it.
"""

from __future__ import annotations

import hashlib
import json
import shutil
import time
from dataclasses import dataclass, field
from pathlib import Path

from grasp_mars.cli.common import DatasetSpec, run_cli
from grasp_mars.cli.compare import compare
from grasp_mars.cli.encode import ENCODER_META, EncodeConfig, EncoderPath, encode
from grasp_mars.cli.eval import EvalConfig, PolicySpec, evaluate
from grasp_mars.cli.generate import GenerateConfig, generate
from grasp_mars.cli.probe_encoder import ProbeEncoderConfig, probe_encoder
from grasp_mars.cli.train_encoder import TrainEncoderConfig, train_encoder
from grasp_mars.data import writer
from grasp_mars.perception.encoder import WEIGHTS_FILE

BASELINES = ("td3bc", "multistep_td3bc", "dense_td3bc", "frameskip_td3bc")
FULL = {
    "dataset_rounds": 300,
    "encoder_steps": 2000,
    "mars_steps": 2000,
    "td3bc_steps": 10000,
    "rounds": 15,
}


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


def _key(**params) -> str:
    return hashlib.sha256(json.dumps(params, sort_keys=True).encode()).hexdigest()[:8]


def _done(out: Path, marker: str) -> bool:
    if (out / marker).exists():
        print(f"[cached] {out}")
        return True
    return False


def _fresh(out: Path) -> None:
    """Remove an interrupted stage's partial folder (only this demo's own output)."""
    if out.exists():
        print(f"removing the interrupted stage {out}")
        shutil.rmtree(out)


def _train(out: Path, argv: list[str]) -> None:
    from grasp_mars.cli.train import main as train_main

    if _done(out, "train_summary.json"):
        return
    resume = (out / "checkpoints" / "last").is_file()
    if not resume:
        _fresh(out)
    code = train_main([*argv, f"--output_dir={out}"] + (["--resume=true"] if resume else []))
    if code != 0:
        raise RuntimeError(f"training into {out} failed (exit {code})")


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
    timings: dict[str, float] = {}

    def timed(name: str, t0: float) -> None:
        timings[name] = timings.get(name, 0.0) + time.perf_counter() - t0

    # 1. dataset
    t0 = time.perf_counter()
    data_dir = root / f"dataset_{_key(r=cfg.dataset_rounds, s=cfg.dataset_seed)}"
    if writer.is_complete(data_dir):
        print(f"[cached] dataset {data_dir}")
    else:
        gen = GenerateConfig(
            output_dir=str(data_dir),
            rounds=cfg.dataset_rounds,
            workers=cfg.workers,
            seed=cfg.dataset_seed,
            resume=data_dir.exists(),
        )
        gen.policy.random.pick = "depth"
        generate(gen)
    timed("dataset", t0)

    # 2. encoder, encoded dataset, probe
    t0 = time.perf_counter()
    enc_dir = root / f"encoder_{_key(d=data_dir.name, steps=cfg.encoder_steps, seed=cfg.seed)}"
    if not _done(enc_dir, WEIGHTS_FILE):
        _fresh(enc_dir)
        train_encoder(
            TrainEncoderConfig(
                dataset=DatasetSpec(root=str(data_dir)),
                output_dir=str(enc_dir),
                steps=cfg.encoder_steps,
                log_every=max(1, cfg.encoder_steps // 10),
                seed=cfg.seed,
            )
        )
    encoded = root / f"encoded_{_key(d=data_dir.name, e=enc_dir.name)}"
    if not _done(encoded, f"meta/{ENCODER_META}"):
        _fresh(encoded)
        encode(
            EncodeConfig(
                dataset=DatasetSpec(root=str(data_dir)),
                encoder=EncoderPath(path=str(enc_dir)),
                output_dir=str(encoded),
            )
        )
    probe_dir = root / f"probe_{enc_dir.name}"
    if _done(probe_dir, "probe_table.md"):
        print((probe_dir / "probe_table.md").read_text())
    else:
        _fresh(probe_dir)
        probe_encoder(
            ProbeEncoderConfig(
                dataset=DatasetSpec(root=str(data_dir)),
                encoder=EncoderPath(path=str(enc_dir)),
                output_dir=str(probe_dir),
                frames="all",
                test_fraction=0.25,
            )
        )
    timed("encoder", t0)

    # 3. MARS, 4. the TD3-BC family
    t0 = time.perf_counter()
    common = [f"--dataset.root={encoded}", f"--seed={cfg.seed}", "--save_every=0"]
    mars_dir = root / f"mars_{_key(d=encoded.name, steps=cfg.mars_steps, seed=cfg.seed)}"
    _train(mars_dir, ["--policy.type=mars", *common, f"--steps={cfg.mars_steps}"])
    timed("mars", t0)
    t0 = time.perf_counter()
    policies = {}
    for kind in ["mars_td3bc", *cfg.baselines]:
        upstream = mars_dir.name if kind == "mars_td3bc" else encoded.name
        out = root / f"{kind}_{_key(u=upstream, steps=cfg.td3bc_steps, seed=cfg.seed)}"
        extra = [f"--policy.mars_path={mars_dir}"] if kind == "mars_td3bc" else []
        _train(out, [f"--policy.type={kind}", *common, f"--steps={cfg.td3bc_steps}", *extra])
        policies[kind] = out
    timed("td3bc", t0)

    # 5. evaluations, 6. comparison
    t0 = time.perf_counter()
    evals = []
    specs = [(k, PolicySpec(path=str(p))) for k, p in policies.items()]
    specs += [("oracle", PolicySpec(type="oracle")), ("random", PolicySpec(type="random"))]
    for name, spec in specs:
        ident = policies[name].name if name in policies else name
        out = root / f"eval_{_key(p=ident, r=cfg.rounds, s=cfg.seed)}_{name}"
        if not _done(out, "eval_table.md"):
            _fresh(out)
            if name == "random":
                spec.random.pick = "depth"
            evaluate(
                EvalConfig(
                    policy=spec,
                    rounds=cfg.rounds,
                    seed=cfg.seed,
                    output_dir=str(out),
                    rerun=cfg.rerun,
                )
            )
        evals.append(out)
    timed("evaluate", t0)
    cmp_dir = root / f"comparison_{_key(e=[e.name for e in evals])}"
    _fresh(cmp_dir)
    print("\n== comparison ==")
    result = compare([str(e) for e in evals], str(cmp_dir))
    timings["total"] = time.perf_counter() - t_start
    print(f"bar chart: {cmp_dir / 'comparison.png'}")
    if cfg.rerun:
        print(f"replays: {root}/eval_*/replays/round_NNN.rrd  (open with: rerun FILE.rrd)")
    print("wall time (s): " + ", ".join(f"{k} {v:.0f}" for k, v in timings.items()))
    (cmp_dir / "demo_timings.json").write_text(json.dumps(timings, indent=2) + "\n")
    return result | {"timings": timings}


def main(argv: list[str] | None = None) -> int:
    return run_cli(DemoConfig, demo, "grasp-mars-demo", argv)


if __name__ == "__main__":
    raise SystemExit(main())
