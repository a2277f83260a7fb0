"""``grasp-mars-demo`` (``make demo``): the pipeline at a small default scale.

For now it records a small random-policy dataset (training objects), trains the depth encoder
briefly on it, encodes it and probes the encoder, then evaluates the oracle and the random
policy on a few pile rounds of the test objects and prints their tables. A stage
whose output already exists is not rerun (an interrupted dataset is resumed), so an
interrupted demo resumes.
"""

from __future__ import annotations

import shutil
from dataclasses import dataclass, field
from pathlib import Path

from grasp_mars.cli.common import DatasetSpec, run_cli
from grasp_mars.cli.encode import ENCODER_META, EncodeConfig, EncoderPath, encode
from grasp_mars.cli.eval import EvalConfig, PolicySpec, evaluate
from grasp_mars.cli.generate import GenerateConfig, generate
from grasp_mars.cli.probe_encoder import ProbeEncoderConfig, probe_encoder
from grasp_mars.cli.train_encoder import TrainEncoderConfig, train_encoder
from grasp_mars.data import writer
from grasp_mars.perception.encoder import WEIGHTS_FILE


@dataclass
class DemoConfig:
    """Run the demo pipeline."""

    output_dir: str = "outputs/demo"
    """Folder for every stage's results (one subfolder per stage)."""
    rounds: int = 5
    """Rounds per evaluation (the paper's protocol uses 15-20)."""
    dataset_rounds: int = 4
    """Rounds of the demo's random-policy dataset."""
    dataset_seed: int = 1
    """Generation seed of the dataset (kept apart from the evaluation seed)."""
    workers: int = 2
    """Worker processes for the dataset."""
    encoder_steps: int = 300
    """Training steps of the demo's depth encoder (a real one trains 2000 on 100+ rounds)."""
    seed: int = 0
    """Evaluation seed."""
    policies: list[str] = field(default_factory=lambda: ["oracle", "random"])
    """Which policies to evaluate."""


def demo(cfg: DemoConfig) -> None:
    root = Path(cfg.output_dir)
    print(
        f"grasp_mars demo -> {root}: a {cfg.dataset_rounds}-round random-policy dataset, a "
        f"{cfg.encoder_steps}-step depth encoder, then {cfg.rounds} pile rounds of 6 test "
        "objects per policy"
    )
    data_dir = root / f"dataset_random_r{cfg.dataset_rounds}_seed{cfg.dataset_seed}"
    if writer.is_complete(data_dir):
        print(f"[cached] dataset {data_dir}")
    else:
        generate(
            GenerateConfig(
                output_dir=str(data_dir),
                rounds=cfg.dataset_rounds,
                workers=cfg.workers,
                seed=cfg.dataset_seed,
                resume=data_dir.exists(),
            )
        )
    _encoder_stages(cfg, root, data_dir)
    for name in cfg.policies:
        out = root / f"eval_{name}_pile_r{cfg.rounds}_seed{cfg.seed}"
        if (out / "eval_table.md").exists():
            print(f"[cached] {out}")
            print((out / "eval_table.md").read_text())
            continue
        evaluate(
            EvalConfig(
                policy=PolicySpec(type=name), rounds=cfg.rounds, seed=cfg.seed, output_dir=str(out)
            )
        )


def _stage(out: Path, done_file: str) -> bool:
    """True if the stage's output is complete; an interrupted one (no ``done_file``) is removed
    so that it can run again (it only ever holds this demo's own partial output)."""
    if (out / done_file).exists():
        print(f"[cached] {out}")
        return True
    if out.exists():
        print(f"removing the interrupted stage {out}")
        shutil.rmtree(out)
    return False


def _encoder_stages(cfg: DemoConfig, root: Path, data_dir: Path) -> None:
    enc_dir = root / f"encoder_s{cfg.encoder_steps}"
    if not _stage(enc_dir, WEIGHTS_FILE):
        train_encoder(
            TrainEncoderConfig(
                dataset=DatasetSpec(root=str(data_dir)),
                output_dir=str(enc_dir),
                steps=cfg.encoder_steps,
                log_every=max(1, cfg.encoder_steps // 10),
            )
        )
    encoded = root / f"{data_dir.name}_encoded"
    if not _stage(encoded, f"meta/{ENCODER_META}"):
        encode(
            EncodeConfig(
                dataset=DatasetSpec(root=str(data_dir)),
                encoder=EncoderPath(path=str(enc_dir)),
                output_dir=str(encoded),
            )
        )
    probe_dir = root / "probe_encoder"
    if _stage(probe_dir, "probe_table.md"):
        print((probe_dir / "probe_table.md").read_text())
    else:
        probe_encoder(
            ProbeEncoderConfig(
                dataset=DatasetSpec(root=str(data_dir)),
                encoder=EncoderPath(path=str(enc_dir)),
                output_dir=str(probe_dir),
                frames="all",
                test_fraction=0.25,
            )
        )


def main(argv: list[str] | None = None) -> int:
    return run_cli(DemoConfig, demo, "grasp-mars-demo", argv)


if __name__ == "__main__":
    raise SystemExit(main())
