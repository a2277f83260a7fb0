"""The pipeline changes tried in ``results/analysis.md`` (``make experiments``), and their table.

    python -m grasp_mars.experiments.experiments_table --run=true   # run the missing ones, then
    python -m grasp_mars.experiments.experiments_table              # only print the table

Each experiment is :func:`~grasp_mars.experiments.reproduce.reproduce` on the first training
seed with one change (:data:`EXPERIMENTS`), reusing the cached dataset, encoder and MARS of
``make reproduce`` (``outputs/reproduce/``); each writes its own small report under
``outputs/experiments/NAME/`` (REPORT.md, summary.json), and an experiment whose REPORT.md
exists is not rerun. The table has one row per changed method of each experiment's
summary.json, next to the first seed of the main run (the same dataset, encoder and MARS); its
command column quotes the config recorded in that summary.json.
"""

from __future__ import annotations

import json
import sys
from dataclasses import dataclass
from pathlib import Path

from grasp_mars.experiments.commands import command_line
from grasp_mars.experiments.reproduce import ReproduceConfig, reproduce
from grasp_mars.io import UserError

ONE_SEED = {"seeds": [0], "variants": ["mars"], "baselines": [], "rerun": False, "candidates": 0}
"""What every experiment shares: the first seed, full MARS, MARS-TD3-BC only, no replays."""


@dataclass(frozen=True)
class Experiment:
    change: dict
    """ReproduceConfig fields on top of :data:`ONE_SEED`."""
    methods: tuple[str, ...]
    """The report rows that show the change."""
    what: str
    """The change, for the table."""


EXPERIMENTS = {
    "grasp_features": Experiment(
        {"grasp_features": True, "candidates": 16},
        ("mars_td3bc_gf", "mars_td3bc_gf_c16"),
        "critic sees the features under the grasp point",
    ),
    "bc_only": Experiment({"alpha": 0.0}, ("mars_td3bc",), "alpha = 0 (pure BC)"),
    "alpha10": Experiment({"alpha": 10.0}, ("mars_td3bc",), "alpha = 10"),
    "candidates64": Experiment(
        {"candidates": 64}, ("mars_td3bc_c64",), "64 critic-ranked prior latents"
    ),
}


@dataclass
class ExperimentsConfig:
    """Run the one-seed pipeline changes of results/analysis.md and print their table."""

    root: str = "outputs/experiments"
    """Folder of the experiments' reports (one subfolder per experiment)."""
    main_summary: str = "results/summary.json"
    """summary.json of the main run (make reproduce), for the unchanged row."""
    output_dir: str = "outputs/reproduce"
    """The main run's stage folder, whose dataset, encoder and MARS the experiments reuse."""
    run: bool = False
    """Run the experiments whose REPORT.md is missing before printing the table."""


def experiment_config(name: str, root: str | Path, output_dir: str) -> ReproduceConfig:
    """The reproduce settings of experiment ``name`` (its report in ``root/name``)."""
    return ReproduceConfig(
        output_dir=output_dir,
        results_dir=str(Path(root) / name),
        **(ONE_SEED | EXPERIMENTS[name].change),
    )


def run_experiments(cfg: ExperimentsConfig) -> None:
    for name in EXPERIMENTS:
        rcfg = experiment_config(name, cfg.root, cfg.output_dir)
        if (Path(rcfg.results_dir) / "REPORT.md").is_file():
            print(f"[done] {rcfg.results_dir}")
            continue
        reproduce(rcfg)


def _seed0(r: dict, k: str) -> str:
    return f"{r[k]['per_seed'][0]:.3f}"


def _row(change: str, r: dict, command: str) -> str:
    cells = [change, r["label"], _seed0(r, "gsr"), _seed0(r, "dr"), _seed0(r, "msr"), command]
    return "| " + " | ".join(cells) + " |"


def table(root: str | Path, main_summary: str | Path) -> str:
    """The markdown table of the experiments found under ``root``."""
    lines = ["| change | method | GSR | DR | MSR | command |", "|---|---|---|---|---|---|"]
    main_summary = Path(main_summary)
    if main_summary.is_file():
        ms = json.loads(main_summary.read_text())["methods"]
        for m in ("mars_td3bc", "mars_td3bc_c16"):
            if m in ms:
                lines.append(_row("none (main run, first seed)", ms[m], "`make reproduce`"))
    for name, exp in EXPERIMENTS.items():
        p = Path(root) / name / "summary.json"
        if not p.is_file():
            continue
        s = json.loads(p.read_text())
        command = command_line(
            "grasp-mars-reproduce", s["config"], ("overwrite_results",), ReproduceConfig
        )
        for m in exp.methods:
            if m in s["methods"]:
                lines.append(_row(exp.what, s["methods"][m], f"`{command}`"))
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    import draccus

    cfg = draccus.parse(config_class=ExperimentsConfig, args=argv)
    try:
        if cfg.run:
            run_experiments(cfg)
    except UserError as e:
        print(f"experiments: error: {e}", file=sys.stderr)
        return 2
    print(table(cfg.root, cfg.main_summary))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
