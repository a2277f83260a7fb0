"""The pipeline changes tried in ``results/analysis.md`` (``make experiments``), and their table.

    python -m grasp_mars.experiments.experiments_table --run=true   # run the missing ones, then
    python -m grasp_mars.experiments.experiments_table              # only print the table

Each experiment is :func:`~grasp_mars.experiments.reproduce.reproduce` on the first training
seed with one change to the headline MARS-TD3-BC (:data:`EXPERIMENTS`), reusing the cached
dataset, encoder and MARS of ``make reproduce`` (``outputs/reproduce/``) except where the
change is the data (then it records its own dataset and trains its own encoder and MARS); each
writes its own small report under ``outputs/experiments/NAME/`` (REPORT.md, summary.json), and
an experiment whose REPORT.md exists is not rerun. The table has one row per changed method of
each experiment's summary.json, next to the first seed of the main run; its command column
quotes the config recorded in that summary.json.
"""

from __future__ import annotations

import json
import sys
from dataclasses import dataclass
from pathlib import Path

from grasp_mars.experiments.commands import command_line
from grasp_mars.experiments.reproduce import ReproduceConfig, reproduce
from grasp_mars.io import UserError

ONE_SEED = {
    "seeds": [0],
    "variants": ["mars"],
    "baselines": [],
    "rerun": False,
    "paper_row": False,
    "packed": False,
    "interval_study": [],
    "latent_dims": [],
    "oracle_intervals": [],
}
"""What every experiment shares: the first seed, full MARS, the headline MARS-TD3-BC only (its
critic, gamma, candidates and refinement are the main run's), the pile only (under the main
run's intervals), no replays, no studies."""


HALF = ReproduceConfig.dataset_rounds // 2
"""The learning curve's smaller dataset: GSR at half the data says whether more would help."""


@dataclass(frozen=True)
class Experiment:
    change: dict
    """ReproduceConfig fields on top of :data:`ONE_SEED`."""
    methods: tuple[str, ...]
    """The report rows that show the change."""
    what: str
    """The change, for the table."""


EXPERIMENTS = {
    "depth_data": Experiment(
        {"pick": "depth", "pick_jitter_m": 0.0},
        ("mars_td3bc", "mars_td3bc_actor"),
        "data: depth picks only, no jitter, no uniform picks (the paper-faithful recording)",
    ),
    "mlp_critic": Experiment(
        {"critic": "mlp"}, ("mars_td3bc", "mars_td3bc_actor"), "sfujim's MLP critic"
    ),
    "gamma099": Experiment(
        {"discount": 0.99}, ("mars_td3bc", "mars_td3bc_actor"), "gamma 0.99 across the round"
    ),
    "no_refine": Experiment(
        {"refine_iters": 0}, ("mars_td3bc",), "candidates without cross-entropy refinement"
    ),
    "candidates16": Experiment({"candidates": 16}, ("mars_td3bc",), "16 candidates, not 64"),
    "bc_only": Experiment(
        {"alpha": 0.0}, ("mars_td3bc", "mars_td3bc_actor"), "alpha = 0 (pure BC actor)"
    ),
    "alpha10": Experiment({"alpha": 10.0}, ("mars_td3bc", "mars_td3bc_actor"), "alpha = 10"),
    "grasp_features": Experiment(
        {"grasp_features": True},
        ("mars_td3bc_gf",),
        "grasp-feature critic (encoder features under the grasp point; gamma 0.99, actor alone)",
    ),
    "half_data": Experiment(
        {"dataset_rounds": HALF},
        ("mars_td3bc", "mars_td3bc_actor"),
        f"{HALF}-round dataset, half the main run's (learning curve; its own encoder and MARS)",
    ),
}
"""Each one change to the headline's configuration, measured on the first seed. An
experiment's actor-alone row separates what the change does to the trained folder from what
it does to the selection."""

MAIN_ROWS = ("mars_td3bc", "mars_td3bc_actor", "mars_td3bc_paper")
"""The main run's rows the experiments are read against (first seed)."""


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
        for m in MAIN_ROWS:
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
