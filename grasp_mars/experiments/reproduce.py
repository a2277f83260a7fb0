"""``grasp-mars-reproduce`` (``make reproduce``): the paper's grasping comparison, end to end.

Every row of the method table (:mod:`grasp_mars.experiments.methods`) the flags select, trained
and evaluated by :func:`~grasp_mars.experiments.pipeline.run_stages` (the dataset, the encoder,
MARS and its ablations with their analyses, MARS-TD3-BC on each latent space, the TD3-BC
baselines, lerobot's ACT and Diffusion Policy, the oracle and the random policies; every
training seed, each evaluated on the 15-round test protocol); then the report: the numbers
collected into ``results_dir/summary.json`` with the figures and the seed-0 encoder, MARS and
MARS-TD3-BC under ``pretrained/`` (:mod:`~.summary`), and ``REPORT.md`` rendered from that
summary alone (:mod:`~.report`).

Every stage is cached by its settings in ``output_dir`` (:mod:`grasp_mars.experiments.stages`),
so an interrupted run resumes where it stopped, and a changed flag reruns only what depends on it.
``grasp-mars-demo`` runs the same stages as this command's small preset
(:mod:`grasp_mars.experiments.demo`).
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path

from grasp_mars.experiments.pipeline import PipelineConfig, check, run_stages
from grasp_mars.experiments.stages import Timings
from grasp_mars.experiments.summary import write_report
from grasp_mars.io import UserError
from grasp_mars.rollout.runner import runner_session


@dataclass
class ReproduceConfig(PipelineConfig):
    """Reproduce the MARS paper's grasping comparison: every method, several seeds, a report
    (--workers, --backend, --ray.*: where the dataset's and every evaluation's rounds run, one
    Ray session for every stage; no result depends on them)."""

    results_dir: str = "results"
    """Where REPORT.md, summary.json, the figures and pretrained/ are written."""
    overwrite_results: bool = False
    """Replace an existing results_dir/REPORT.md (and what the report writes next to it)."""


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
            f"{cfg.lerobot_baselines}, {cfg.rounds} evaluation rounds per policy"
        )
        runs = run_stages(cfg, timings)
    timings.add("last_run_total", time.perf_counter() - t_start)
    return write_report(cfg, Path(cfg.results_dir), runs, timings.values)
