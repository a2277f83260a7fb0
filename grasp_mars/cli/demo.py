"""``grasp-mars-demo`` (``make demo``): the pipeline at a small default scale.

For now it records a small random-policy dataset (training objects), then evaluates the oracle
and the random policy on a few pile rounds of the test objects and prints their tables. A stage
whose output already exists is not rerun (an interrupted dataset is resumed), so an
interrupted demo resumes.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from grasp_mars.cli.common import run_cli
from grasp_mars.cli.eval import EvalConfig, PolicySpec, evaluate
from grasp_mars.cli.generate import GenerateConfig, generate
from grasp_mars.data import writer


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
    seed: int = 0
    """Evaluation seed."""
    policies: list[str] = field(default_factory=lambda: ["oracle", "random"])
    """Which policies to evaluate."""


def demo(cfg: DemoConfig) -> None:
    root = Path(cfg.output_dir)
    print(
        f"grasp_mars demo -> {root}: a {cfg.dataset_rounds}-round random-policy dataset, then "
        f"{cfg.rounds} pile rounds of 6 test objects per policy"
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
                seed=cfg.seed,
                resume=data_dir.exists(),
            )
        )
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


def main(argv: list[str] | None = None) -> int:
    return run_cli(DemoConfig, demo, "grasp-mars-demo", argv)


if __name__ == "__main__":
    raise SystemExit(main())
