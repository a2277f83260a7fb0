"""``grasp-mars-demo`` (``make demo``): the pipeline at a small default scale.

For now (the foundation) it evaluates the oracle and the random policy on a few pile rounds
of the test objects and prints their tables. A stage whose output folder already holds results
is not rerun: its table is printed again, so an interrupted demo resumes.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from grasp_mars.cli.common import run_cli
from grasp_mars.cli.eval import EvalConfig, PolicySpec, evaluate


@dataclass
class DemoConfig:
    """Run the demo pipeline."""

    output_dir: str = "outputs/demo"
    """Folder for every stage's results (one subfolder per stage)."""
    rounds: int = 5
    """Rounds per evaluation (the paper's protocol uses 15-20)."""
    seed: int = 0
    """Evaluation seed."""
    policies: list[str] = field(default_factory=lambda: ["oracle", "random"])
    """Which policies to evaluate."""


def demo(cfg: DemoConfig) -> None:
    root = Path(cfg.output_dir)
    print(f"grasp_mars demo: {cfg.rounds} pile rounds of 6 test objects per policy -> {root}")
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
