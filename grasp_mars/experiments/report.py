"""The reproduction report: ``REPORT.md``, ``summary.json``, the figures and ``pretrained/``.

:func:`write_report` computes everything from the folders ``grasp-mars-reproduce`` wrote
(:class:`~grasp_mars.experiments.stages.Runs`) into ``summary.json``, draws the figures, and
:func:`render` turns that summary alone into the markdown, so a report can be re-rendered from
its ``summary.json``. The commands it quotes are read from each stage's recorded config
(:mod:`grasp_mars.experiments.commands`), not retyped from the reproduce flags.
"""

from __future__ import annotations

import shutil
from pathlib import Path

from grasp_mars.experiments.aggregate import (
    ABLATION_METHODS,
    BASELINE_METHODS,
    METRICS,
    aggregate_mars,
    aggregate_methods,
    dataset_stats,
    first_seed_diagnostics,
    goal_checks,
    hardware,
    label,
    train_log,
    write_pretrained,
)
from grasp_mars.experiments.commands import command_line, command_of
from grasp_mars.experiments.figures import (
    MARS_CURVE_KEYS,
    plot_comparison,
    plot_learning_curves,
    plot_paths,
)
from grasp_mars.experiments.stages import Runs
from grasp_mars.io import markdown_table, read_json_dict, write_json

REPLAY_METHODS = ("mars_td3bc", "multistep_td3bc", "td3bc", "dense_td3bc", "oracle", "random")
"""The methods whose first-seed round 0 ``replay_paths.png`` shows (those evaluated)."""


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
            if e["dir"] and e["dir"] not in trained:  # a _cK row evaluates a listed policy
                trained.add(e["dir"])
                add(seed, e["method"], e["dir"])
            add(seed, f"eval {e['method']}", e["eval"])
    return rows


def first_seed_replays(evals: list[dict], first_seed: int) -> dict[str, str]:
    """Round 0's replay file of each :data:`REPLAY_METHODS` method evaluated with one."""
    replays = {}
    for m in REPLAY_METHODS:
        for e in evals:
            if e["method"] == m and e["seed"] in (first_seed, None):
                rrd = Path(e["eval"]) / "replays" / "round_000.rrd"
                if rrd.is_file():
                    replays[m] = str(rrd)
    return replays


def write_report(cfg, results_dir: Path, runs: Runs, timings: dict) -> dict:
    """``results_dir``: ``summary.json``, ``REPORT.md``, ``figures/`` and ``pretrained/`` of
    the run ``cfg`` (a ReproduceConfig) made; returns the summary."""
    results_dir.mkdir(parents=True, exist_ok=True)
    fig_dir = results_dir / "figures"
    fig_dir.mkdir(exist_ok=True)
    first_seed = cfg.seeds[0]
    methods = aggregate_methods(runs.evals)
    ablation = aggregate_mars(runs.mars_runs)
    for v, a in ablation.items():
        shutil.copyfile(Path(a["analysis_dirs"][0]) / "tsne.png", fig_dir / f"tsne_{v}.png")

    # figures
    plot_comparison(methods, fig_dir / "comparison.png")
    td_runs = {m: r["policy_dirs"] for m, r in methods.items() if r["policy_dirs"]}
    td_runs = {m: d for m, d in td_runs.items() if "_c" not in m.removeprefix("mars_td3bc")}
    plot_learning_curves(
        td_runs,
        ["q_mean", "critic_loss", "bc_loss"],
        fig_dir / "learning_curves.png",
        "TD3-BC training (mean over seeds; band = min..max)",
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
        plot_paths(replays, fig_dir / "replay_paths.png")

    mars0 = next(
        (e for e in runs.evals if e["method"] == "mars_td3bc" and e["seed"] == first_seed), None
    )
    pretrained = write_pretrained(results_dir, runs.enc_dir, Path(mars0["dir"])) if mars0 else {}
    diagnostics, skipped = first_seed_diagnostics(runs.evals, first_seed, runs.encoded)
    probe = read_json_dict(runs.probe_dir / "probe.json", "encoder probe")
    first_info = read_json_dict(Path(runs.evals[0]["eval"]) / "eval_info.json")
    config = {k: getattr(cfg, k) for k in cfg.__dataclass_fields__}
    summary = {
        "methods": {
            m: {
                k: r[k]
                for k in (
                    "label",
                    "seeds",
                    *METRICS,
                    "mean_jerk_m_s3",
                    "time_per_object_s",
                    "rounds",
                )
            }
            for m, r in methods.items()
        },
        "goal": goal_checks(methods),
        "ablation": {
            v: {k: a[k] for k in ("recon_error_cm", "latent_delta_spearman")}
            for v, a in ablation.items()
        },
        "dataset": dataset_stats(runs.data_dir),
        "encoder_probe": {k: probe.get(k) for k in ("trained_xy_error_m", "random_xy_error_m")},
        "diagnostics_first_seed": diagnostics,
        "diagnostics_skipped": skipped,
        "pretrained_mb": pretrained,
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
    write_json(results_dir / "summary.json", summary)
    probe_md = runs.probe_dir / "probe_table.md"
    analysis = results_dir / "analysis.md"
    text = render(
        summary,
        probe_md=probe_md.read_text() if probe_md.is_file() else "",
        analysis_md=analysis.read_text() if analysis.is_file() else None,
    )
    (results_dir / "REPORT.md").write_text(text)
    print(f"wrote {results_dir / 'REPORT.md'} and {results_dir / 'summary.json'}")
    return summary


# ---- rendering: summary.json -> markdown ----------------------------------------------------
def _fmt(d: dict | None, nd: int = 3) -> str:
    if not d:
        return "-"
    return f"{d['mean']:.{nd}f} ± {d['std']:.{nd}f}"


def _order(methods: dict) -> list[str]:
    first = ["mars_td3bc", *[m for m in methods if m.startswith("mars_td3bc_c")]]
    first += ["mars_td3bc_gf", *[m for m in methods if m.startswith("mars_td3bc_gf_c")]]
    rest = [*BASELINE_METHODS, *ABLATION_METHODS, "oracle", "random"]
    seen = [m for m in first + rest if m in methods]
    return seen + [m for m in methods if m not in seen]


def _main_table(methods: dict) -> str:
    rows = []
    for m in _order(methods):
        r = methods[m]
        rows.append(
            [
                r["label"],
                len(r["seeds"]) if r["seeds"][0] is not None else "-",
                r["rounds"],
                _fmt(r["gsr"]),
                _fmt(r["dr"]),
                _fmt(r["msr"]),
                _fmt(r["mean_jerk_m_s3"], 1),
                _fmt(r["time_per_object_s"], 1),
            ]
        )
    return markdown_table(
        ["method", "seeds", "rounds", "GSR", "DR", "MSR", "jerk (m/s^3)", "s per object"], rows
    )


def _ablation_table(ablation: dict, methods: dict) -> str:
    rows = []
    for v, a in ablation.items():
        r = methods.get("mars_td3bc" if v == "mars" else f"mars_td3bc_{v}")
        rows.append(
            [
                v,
                _fmt(a["recon_error_cm"], 2),
                _fmt(a["latent_delta_spearman"], 3),
                _fmt(r["gsr"]) if r else "-",
                _fmt(r["dr"]) if r else "-",
                _fmt(r["msr"]) if r else "-",
            ]
        )
    header = [
        "MARS latent space",
        "held-out recon error (cm)",
        "latent-delta Spearman",
        "MARS-TD3-BC GSR",
        "DR",
        "MSR",
    ]
    return markdown_table(header, rows)


def _goal_table(goal: dict) -> str:
    rows = [
        [
            label(name),
            m.upper(),
            f"{r[m]['value']:.3f}",
            "yes" if r[m]["reaches_goal"] else f"no (short by {r[m]['short_of_goal']:.3f})",
            f"{label(r[m]['best_baseline'])} {r[m]['best_baseline_value']:.3f}"
            if r[m]["best_baseline"]
            else "- (none run)",
            f"{r[m]['lead']:+.3f}",
            "yes" if r[m]["leads_by_margin"] else "no",
        ]
        for name, r in goal.items()
        for m in METRICS
    ]
    return markdown_table(
        ["method", "metric", "value", ">= 0.90", "best baseline", "lead", ">= +0.10"], rows
    )


def _diagnostics_table(diagnostics: dict) -> str:
    rows = [
        [
            label(m),
            f"{d['critic_auc']:.3f} / {d['critic_advantage_auc']:.3f}",
            f"{d['grasp_point_error_cm']:.1f} ({d['grasp_point_error_constant_cm']:.1f})",
            "{policy:.1f} / {recorded:.1f} / {constant:.1f}".format(**d["nearest_object_xy_cm"]),
            f"{d['actor_saturated']:.3f}",
            f"{d['bc_target_clipped']:.3f}" if "bc_target_clipped" in d else "-",
            f"{d['decoder_state_sensitivity_cm']:.1f}"
            if "decoder_state_sensitivity_cm" in d
            else "-",
            f"{d['nearest_object_xy_cm']['prior_samples']:.1f}"
            if "prior_samples" in d["nearest_object_xy_cm"]
            else "-",
        ]
        for m, d in diagnostics.items()
    ]
    header = [
        "policy (first seed)",
        "critic AUC, Q / advantage",
        "grasp point error (constant pick) (cm)",
        "nearest object xy, policy / recorded / constant (cm)",
        "actor outputs saturated",
        "BC targets outside the MARS bounds",
        "decoder state sensitivity (cm)",
        "nearest object xy, MARS prior samples (cm)",
    ]
    return markdown_table(header, rows)


def _wall_table(wall: dict, dataset: dict) -> str:
    names = {
        "dataset": "dataset (inside grasp-mars-reproduce)",
        "encoder": "encoder training, encoding, probe",
        "mars": "MARS training (all variants and seeds)",
        "mars_analysis": "MARS analyses",
        "td3bc": "TD3-BC training (all policies and seeds)",
        "evaluate": "evaluations",
        "last_run_total": "sum of completed grasp-mars-reproduce runs",
    }
    rows = [[names.get(k, k), f"{v / 60:.1f}"] for k, v in wall.items()]
    rows.insert(
        0, ["dataset generation (generate_stats.json)", f"{dataset['generate_wall_s'] / 60:.1f}"]
    )
    return markdown_table(["stage", "wall (min)"], rows)


def _commands_md(commands: dict, first_seed) -> list[str]:
    """The reproduce line, then every stage's recorded command: the shared stages and the
    first seed's in full, the other seeds' folded (they differ in --seed and folders)."""

    def block(rows: list[dict]) -> list[str]:
        out, seed = ["```"], object()
        for r in rows:
            if r["seed"] != seed:
                seed = r["seed"]
                out.append("# shared stages" if seed is None else f"# training seed {seed}")
            out.append(r["command"])
        return [*out, "```"]

    reproduce = commands["reproduce"]
    shown = [r for r in commands["stages"] if r["seed"] in (None, first_seed)]
    folded = [r for r in commands["stages"] if r["seed"] not in (None, first_seed)]
    lines = [
        "```",
        reproduce + ("   # = make reproduce" if reproduce == "grasp-mars-reproduce" else ""),
        "```",
        "",
        "which ran the stages below, each quoted from the config recorded in its folder "
        "(`train_config.json`, `generate_config.json`, `eval_info.json`, `probe.json`, "
        "`mars_analysis.json`, an encoded dataset's `meta/grasp_mars_encoder.json`) as the flags "
        "that differ from the command's defaults:",
        "",
        *block(shown),
        "",
    ]
    if folded:
        other = sorted({r["seed"] for r in folded})
        lines += [
            f"<details><summary>training seed{'s' if len(other) > 1 else ''} "
            f"{', '.join(map(str, other))} "
            f"({len(folded)} commands)</summary>",
            "",
            *block(folded),
            "",
            "</details>",
            "",
        ]
    return lines


def render(summary: dict, probe_md: str = "", analysis_md: str | None = None) -> str:
    """REPORT.md from ``summary`` (as :func:`write_report` writes ``summary.json``), the
    encoder probe's table and ``results/analysis.md``'s text (None: not written yet)."""
    c = summary["config"]
    d = summary["dataset"]
    methods, ablation, goal = summary["methods"], summary["ablation"], summary["goal"]
    diagnostics = summary["diagnostics_first_seed"]
    skipped = summary.get("diagnostics_skipped", {})
    results = c["results_dir"]
    met = ", ".join(f"{label(n)}: {'yes' if r['met'] else 'no'}" for n, r in goal.items())
    n_diag = next(iter(diagnostics.values()))["held_out_interactions"] if diagnostics else 0
    hw = summary["hardware"]
    vers = ", ".join(f"{k} {v}" for k, v in summary["versions"].items())
    pre = summary["pretrained_mb"]
    pre_md = (
        "\n".join(f"- `{results}/pretrained/{k}/` ({v} MB)" for k, v in pre.items())
        if "skipped" not in pre
        else f"not copied: {pre['skipped']}"
    )
    skipped_md = (
        ["Not diagnosed: " + "; ".join(f"{label(m)} ({why})" for m, why in skipped.items()), ""]
        if skipped
        else []
    )
    tsne = (
        [
            "t-SNE of held-out latents (first seed; colour: transition scale): "
            + ", ".join(f"[{v}](figures/tsne_{v}.png)" for v in ablation),
            "",
            f"![t-SNE MARS](figures/tsne_{next(iter(ablation))}.png)",
            "",
        ]
        if ablation
        else []
    )
    lines = [
        "# Reproducing the MARS paper's grasping comparison",
        "",
        "Generated by `grasp-mars-reproduce` (`make reproduce`) from the folders it trained and "
        "evaluated; every number below comes from the committed code. Figures are in "
        f"`{results}/figures/`, every aggregated number in `{results}/summary.json`.",
        "",
        "## Setup",
        "",
        f"- Dataset: {d['rounds']} random-policy rounds (depth-pixel picks, smooth waypoint noise, "
        f"pile of 6 training objects, 6 interactions per round): {d['frames']:,} frames, "
        f"{d['attempts']:,} grasp attempts, {d['successes']:,} successes (the recording policy's "
        f"GSR {d['gsr']:.3f}), {d['mb']:.0f} MB.",
        f"- Encoder: {c['encoder_steps']} steps; probe below. MARS: {c['mars_steps']} steps, "
        f"encoder condition `{c['mars_encoder_states']}`. TD3-BC: {c['td3bc_steps']} steps, batch "
        f"128, alpha {c['alpha']}. Training seeds {c['seeds']} (MARS and TD3-BC alike).",
        f"- Evaluation: {c['rounds']} pile rounds of 6 test objects, evaluation seed "
        f"{c['eval_seed']} (the same scenes for every method), observation every 16 waypoints.",
        "",
        "## Results (mean ± std over training seeds)",
        "",
        _main_table(methods),
        "![comparison](figures/comparison.png)",
        "",
        "## Goal check",
        "",
        "Goal: MARS-TD3-BC GSR, DR and MSR >= 0.90 and >= 0.10 ahead of every baseline "
        "(TD3-BC baselines and MARS ablations).",
        "",
        _goal_table(goal),
        f"Goal met: **{met}**.",
        "",
        "## Ablation of the latent space (mean ± std over seeds)",
        "",
        _ablation_table(ablation, methods),
        *tsne,
        "## Learning curves",
        "",
        "![TD3-BC](figures/learning_curves.png)",
        "",
        "![MARS](figures/mars_learning_curves.png)",
        "",
        "## Sample replay paths",
        "",
        (
            "![paths](figures/replay_paths.png)\n\nFull replays (first seed, every round): "
            f"`{c['output_dir']}/eval_*/replays/round_NNN.rrd` (`rerun FILE.rrd`)."
            if summary.get("replays")
            else "(no replays)"
        ),
        "",
        "## Diagnostics on the held-out episodes",
        "",
        f"{n_diag} held-out interactions (the last 10 % of episodes, unseen in training). "
        "Critic AUC: how often min(Q1, Q2) of a recorded sequence ranks a successful grasp above "
        "a failed one (0.5 = chance); advantage: the same after subtracting the mean Q of 16 "
        "other recorded sequences in that state, so only the action's value counts. Grasp point "
        "error: distance from the policy's grasp waypoint (waypoint 7) to the recorded one, over "
        "recorded successes (in brackets: always picking the training data's mean grasp point). "
        "Nearest object: xy distance from the grasp point to the nearest object centre on the "
        "table (privileged state), for the policy, the recorded picks and the constant pick. "
        "Decoder state sensitivity: how far the decoded grasp point moves when the actor's "
        "latents are decoded in shuffled states (0 = MARS ignores the scene).",
        "",
        _diagnostics_table(diagnostics),
        *skipped_md,
        "## Encoder probe",
        "",
        probe_md,
        "## Analysis",
        "",
        analysis_md if analysis_md is not None else f"(no {results}/analysis.md yet)\n",
        "## Pretrained models",
        "",
        pre_md,
        "",
        "Re-evaluate without retraining: `grasp-mars-eval "
        f"--policy.path={results}/pretrained/mars_td3bc --output_dir=outputs/eval_pretrained` "
        "(the folder carries its encoder and MARS).",
        "",
        "## Commands",
        "",
        *_commands_md(summary["commands"], c["seeds"][0]),
        "## Hardware, wall time, versions",
        "",
        f"- {hw['cpu']}, {hw['cpu_count']} cores, {hw['memory_gb']} GB RAM, {hw['gpu']}; "
        f"{hw['platform']}.",
        f"- Versions: {vers}.",
        "",
        "Wall time per stage, summed over every grasp-mars-reproduce run that used this output "
        "folder (here also the one-seed experiments of the analysis; cached stages add nothing; "
        "the dataset's generation excludes its final merge):",
        "",
        _wall_table(summary["wall_s"], d),
    ]
    return "\n".join(lines) + "\n"
