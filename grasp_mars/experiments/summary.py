"""The report's numbers, collected: ``summary.json``, the figures and ``pretrained/``.

:func:`summarize` computes everything the report says from the folders ``grasp-mars-reproduce``
wrote (:class:`~grasp_mars.experiments.stages.Runs`): the aggregated rows (:mod:`~.aggregate`),
the goal check, the first seed's diagnostics, the training costs, the encoder probe, every
stage's recorded command (:mod:`~.commands`); it draws the figures (:mod:`~.figures`) and copies
the pretrained folder. :func:`write_report` writes that summary and ``REPORT.md``, rendered from
the summary alone (:mod:`~.report`), so a report can be re-rendered from its ``summary.json``
(``grasp-mars-report``).
"""

from __future__ import annotations

import shutil
from dataclasses import asdict
from pathlib import Path

from grasp_mars.experiments.aggregate import (
    GOAL_PACKED,
    METRICS,
    aggregate_mars,
    aggregate_methods,
    dataset_stats,
    first_seed_diagnostics,
    gate_checks,
    goal_check,
    hardware,
    interval_goal_check,
    lerobot_train_check,
    single_step_checks,
    studies,
    train_log,
    training_costs,
    wrist_goal_check,
    write_pretrained,
)
from grasp_mars.experiments.commands import command_line, command_of
from grasp_mars.experiments.figures import (
    MARS_CURVE_KEYS,
    plot_comparison,
    plot_interval_study,
    plot_latent_study,
    plot_learning_curves,
    plot_paths,
)
from grasp_mars.experiments.methods import (
    HEADLINE,
    LEROBOT_METHODS,
    PATHS,
    in_group,
    interval_methods,
    interval_words,
    packed_methods,
    pile_methods,
)
from grasp_mars.experiments.pipeline import selection
from grasp_mars.experiments.report import render
from grasp_mars.experiments.stages import Runs
from grasp_mars.io import read_json_dict, write_json
from grasp_mars.policies.mars.configuration_mars import MarsConfig

SUMMARY_KEYS = ("label", "seeds", *METRICS, "mean_jerk_m_s3", "time_per_object_s", "rounds")
"""A row's fields in summary.json (the rest of an aggregated row names folders)."""


def stage_commands(runs: Runs) -> list[dict]:
    """Every stage folder of ``runs`` in pipeline order, each as ``{"seed", "stage",
    "command"}`` (seed None: shared by all seeds), the command read from the folder's record."""
    rows: list[dict] = []

    def add(seed, stage: str, folder) -> None:
        rows.append({"seed": seed, "stage": stage, "command": command_of(folder)})

    add(None, "dataset", runs.data_dir)
    add(None, "encoder", runs.enc_dir)
    add(None, "encoded dataset", runs.encoded)
    add(None, "encoder probe", runs.probe_dir)
    for folder in runs.exports:
        add(None, "export for lerobot", folder)
    for e in runs.evals:
        if e["seed"] is None:
            add(None, f"eval {e['method']}", e["eval"])
    seeds = [r["seed"] for r in runs.mars_runs] + [e["seed"] for e in runs.evals]
    trained: set[str] = set()
    for seed in dict.fromkeys(s for s in seeds if s is not None):
        for r in runs.mars_runs:
            if r["seed"] == seed:
                add(seed, f"MARS {r['variant']}", r["dir"])
                if r.get("analysis"):
                    add(seed, f"analysis of MARS {r['variant']}", r["analysis"])
        for e in runs.evals:
            if e["seed"] != seed:
                continue
            if e["dir"] and e["dir"] not in trained:  # actor-alone, packed: a listed policy
                trained.add(e["dir"])
                add(seed, e["method"], e["dir"])
            add(seed, f"eval {e['method']}", e["eval"])
    return rows


def first_seed_replays(evals: list[dict], first_seed: int) -> dict[str, str]:
    """Round 0's replay file of each PATHS row (those evaluated with replays: the first seed's
    pile rows and the scripted ones) evaluated with one."""
    replays = {}
    for m in in_group(PATHS):
        for e in evals:
            if e["method"] == m and e["seed"] in (first_seed, None):
                rrd = Path(e["eval"]) / "replays" / "round_000.rrd"
                if rrd.is_file():
                    replays[m] = str(rrd)
    return replays


def trained_runs(methods: dict) -> dict[str, list[str]]:
    """Per method, its policy folders, each folder once: the actor-alone and packed rows
    evaluate the headline's folders again, whose learning curve is the headline's."""
    runs: dict[str, list[str]] = {}
    seen: set[str] = set()
    for m, r in methods.items():
        dirs = [d for d in r["policy_dirs"] if d not in seen]
        seen.update(dirs)
        if dirs:
            runs[m] = dirs
    return runs


def draw_figures(
    fig_dir: Path, methods: dict, ablation: dict, runs: Runs, first_seed, config: dict, study: dict
) -> dict:
    """``fig_dir``'s figures: the comparison charts (pile, packed, each of the run's
    ``eval_intervals``), the sensitivity plots of the two studies (``study``, as
    :func:`~grasp_mars.experiments.aggregate.studies` gives them), the learning curves (TD3-BC,
    MARS), the t-SNE of each latent space and the first seed's replay paths. Returns the replays
    the paths were drawn from."""
    fig_dir.mkdir(parents=True, exist_ok=True)
    labels = {m: r["label"] for m, r in methods.items()}
    for v, a in ablation.items():
        shutil.copyfile(Path(a["analysis_dirs"][0]) / "tsne.png", fig_dir / f"tsne_{v}.png")
    plot_comparison(pile_methods(methods), fig_dir / "comparison.png", title="pile")
    packed = packed_methods(methods)
    if packed:
        path = fig_dir / "comparison_packed.png"
        plot_comparison(packed, path, goal=GOAL_PACKED, title="packed layout")
    for interval in config.get("eval_intervals") or []:
        rows = interval_methods(methods, interval)
        if rows:
            title = f"pile, intervals {interval_words(interval)}"
            plot_comparison(rows, fig_dir / f"comparison_{interval}.png", goal=0.8, title=title)
    if study["interval"]:
        plot_interval_study(study["interval"], fig_dir / "interval_study.png", labels)
    if len(study["latent_dim"]) > 1:
        where = interval_words(study["latent_interval"])
        plot_latent_study(study["latent_dim"], fig_dir / "latent_study.png", where)
    plot_learning_curves(
        trained_runs(pile_methods(methods)),
        ["q_mean", "critic_loss", "bc_loss"],
        fig_dir / "learning_curves.png",
        "TD3-BC training (mean over seeds; band = min..max)",
        labels,
    )
    first_log = train_log(runs.mars_runs[0]["dir"]) if runs.mars_runs else []
    mars_keys = [k for k in MARS_CURVE_KEYS if any(k in h for h in first_log)]
    if mars_keys:
        plot_learning_curves(
            {f"MARS {v}": a["mars_dirs"] for v, a in ablation.items()},
            mars_keys,
            fig_dir / "mars_learning_curves.png",
            "MARS training (mean over seeds; band = min..max)",
        )
    replays = first_seed_replays(runs.evals, first_seed)
    if replays:
        plot_paths(replays, fig_dir / "replay_paths.png", labels)
    return replays


def ship_pretrained(cfg, results_dir: Path, runs: Runs) -> tuple[dict, dict]:
    """``results_dir/pretrained/`` from the first seed's headline folder, with the headline's
    acting settings; returns (MB per model or {"skipped": why}, those settings), both {} when
    the headline was not evaluated."""
    first = next(
        (e for e in runs.evals if e["method"] == HEADLINE and e["seed"] == cfg.seeds[0]), None
    )
    if first is None:
        return {}, {}
    acting = selection(cfg)[0]  # the headline's, as its evaluation passed them
    return write_pretrained(results_dir, runs.enc_dir, Path(first["dir"]), acting), acting


def encoder_probe(probe_dir: Path) -> dict:
    """The probe's two errors and its markdown table (what the report shows)."""
    probe = read_json_dict(probe_dir / "probe.json", "encoder probe")
    table = probe_dir / "probe_table.md"
    return {
        **{k: probe.get(k) for k in ("trained_xy_error_m", "random_xy_error_m")},
        "table_md": table.read_text() if table.is_file() else "",
    }


def lerobot_points(runs: Runs) -> dict:
    """Where each lerobot row's policy grasps on the held-out interactions
    (:func:`~grasp_mars.analysis.grasp_points.lerobot_grasp_points`); {} without lerobot rows,
    ``{"skipped": why}`` when a folder cannot be read."""
    from grasp_mars.analysis import grasp_points

    folders = {}
    for e in runs.evals:
        if e["method"] in LEROBOT_METHODS and e["dir"]:
            folders.setdefault(e["method"], e["dir"])
    if not folders:
        return {}
    try:
        points = grasp_points.lerobot_grasp_points(
            runs.data_dir, runs.encoded, list(folders.values())
        )
    except (OSError, ValueError, KeyError) as e:
        print(f"lerobot grasp points skipped: {e}")
        return {"skipped": str(e).splitlines()[0] if str(e) else type(e).__name__}
    rows = {m: points[str(d)] for m, d in folders.items()}
    return {k: points[k] for k in ("held_out_interactions", "recorded")} | {"rows": rows}


def summarize(cfg, results_dir: Path, runs: Runs, timings: dict) -> dict:
    """Everything the report of the run ``cfg`` (a ReproduceConfig) says, as summary.json
    holds it; draws ``results_dir/figures/`` and writes ``results_dir/pretrained/`` on the way."""
    first_seed = cfg.seeds[0]
    config = asdict(cfg)  # nested sections (--ray.*) as dicts, as every config is recorded
    methods = aggregate_methods(runs.evals, config)
    ablation = aggregate_mars(runs.mars_runs)
    study = studies(methods, MarsConfig.latent_dim, config.get("study_rounds"))
    replays = draw_figures(
        results_dir / "figures", methods, ablation, runs, first_seed, config, study
    )
    pretrained, acting = ship_pretrained(cfg, results_dir, runs)
    diagnostics, skipped = first_seed_diagnostics(
        runs.evals, first_seed, runs.encoded, cfg.candidates
    )
    first_info = read_json_dict(Path(runs.evals[0]["eval"]) / "eval_info.json")
    return {
        "methods": {m: {k: r[k] for k in SUMMARY_KEYS} for m, r in methods.items()},
        "goal": goal_check(methods),
        "interval_goal": interval_goal_check(methods),
        "wrist_goal": wrist_goal_check(methods),
        "lerobot_train": lerobot_train_check(methods),
        "studies": study,
        "training": training_costs(pile_methods(methods), runs.enc_dir),
        "ablation": {
            v: {k: a[k] for k in ("recon_error_cm", "latent_delta_spearman")}
            for v, a in ablation.items()
        },
        "dataset": dataset_stats(runs.data_dir),
        "encoder_probe": encoder_probe(runs.probe_dir),
        "diagnostics_first_seed": diagnostics,
        "diagnostics_skipped": skipped,
        "gates_first_seed": gate_checks(diagnostics),
        "single_step_first_seed": single_step_checks(runs.evals, first_seed, runs.encoded),
        "lerobot_grasp_points": lerobot_points(runs),
        "pretrained_mb": pretrained,
        "pretrained_acting": acting,
        "replays": replays,
        "config": config,
        "commands": {
            "reproduce": command_line(
                "grasp-mars-reproduce", config, ("overwrite_results",), type(cfg)
            ),
            "stages": stage_commands(runs),
        },
        "wall_s": timings,
        "hardware": hardware(),
        "versions": first_info.get("versions", {}),
    }


def write_report(cfg, results_dir: Path, runs: Runs, timings: dict) -> dict:
    """``results_dir``: ``summary.json`` (:func:`summarize`), ``REPORT.md`` rendered from it,
    ``figures/`` and ``pretrained/`` of the run ``cfg`` (a ReproduceConfig) made; returns the
    summary."""
    results_dir.mkdir(parents=True, exist_ok=True)
    summary = summarize(cfg, results_dir, runs, timings)
    write_json(results_dir / "summary.json", summary)
    analysis = results_dir / "analysis.md"
    text = render(summary, analysis.read_text() if analysis.is_file() else None)
    (results_dir / "REPORT.md").write_text(text)
    print(f"wrote {results_dir / 'REPORT.md'} and {results_dir / 'summary.json'}")
    return summary
