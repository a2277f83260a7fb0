"""The reproduction report: ``REPORT.md``, ``summary.json``, the figures and ``pretrained/``.

:func:`write_report` computes everything from the folders ``grasp-mars-reproduce`` wrote
(:class:`~grasp_mars.experiments.stages.Runs`) into ``summary.json``, draws the figures, and
:func:`render` turns that summary alone into the markdown, so a report can be re-rendered from
its ``summary.json``. The commands it quotes are read from each stage's recorded config
(:mod:`grasp_mars.experiments.commands`), not retyped from the reproduce flags.
"""

from __future__ import annotations

import shutil
from dataclasses import asdict
from pathlib import Path

from grasp_mars.experiments.aggregate import (
    ABLATION_METHODS,
    BASELINE_METHODS,
    CHANGE_METHODS,
    CRITIC_NAMES,
    GATES,
    GOAL_PACKED,
    LEROBOT_METHODS,
    MARGIN,
    METRICS,
    PACKED,
    aggregate_mars,
    aggregate_methods,
    dataset_stats,
    first_seed_diagnostics,
    gate_checks,
    goal_check,
    hardware,
    label,
    train_log,
    training_costs,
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

REPLAY_METHODS = (
    "mars_td3bc",
    "mars_td3bc_paper",
    "multistep_td3bc",
    "td3bc",
    "oracle",
    "random_data",
    "random",
)
"""The methods whose first-seed round 0 ``replay_paths.png`` shows (those evaluated with
replays: the pile rows of the first seed and the scripted policies)."""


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
    """Round 0's replay file of each :data:`REPLAY_METHODS` method evaluated with one."""
    replays = {}
    for m in REPLAY_METHODS:
        for e in evals:
            if e["method"] == m and e["seed"] in (first_seed, None):
                rrd = Path(e["eval"]) / "replays" / "round_000.rrd"
                if rrd.is_file():
                    replays[m] = str(rrd)
    return replays


def pile_methods(methods: dict) -> dict:
    return {m: r for m, r in methods.items() if not m.endswith(PACKED)}


def packed_methods(methods: dict) -> dict:
    return {m: r for m, r in methods.items() if m.endswith(PACKED)}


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


def write_report(cfg, results_dir: Path, runs: Runs, timings: dict) -> dict:
    """``results_dir``: ``summary.json``, ``REPORT.md``, ``figures/`` and ``pretrained/`` of
    the run ``cfg`` (a ReproduceConfig) made; returns the summary."""
    results_dir.mkdir(parents=True, exist_ok=True)
    fig_dir = results_dir / "figures"
    fig_dir.mkdir(exist_ok=True)
    first_seed = cfg.seeds[0]
    config = asdict(cfg)  # nested sections (--ray.*) as dicts, as every config is recorded
    methods = aggregate_methods(runs.evals, config)
    labels = {m: r["label"] for m, r in methods.items()}
    ablation = aggregate_mars(runs.mars_runs)
    for v, a in ablation.items():
        shutil.copyfile(Path(a["analysis_dirs"][0]) / "tsne.png", fig_dir / f"tsne_{v}.png")

    # figures: the pile's methods in one chart, the packed layout's in another
    plot_comparison(pile_methods(methods), fig_dir / "comparison.png", title="pile")
    packed = packed_methods(methods)
    if packed:
        path = fig_dir / "comparison_packed.png"
        plot_comparison(packed, path, goal=GOAL_PACKED, title="packed layout")
    plot_learning_curves(
        trained_runs(methods),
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

    mars0 = next(
        (e for e in runs.evals if e["method"] == "mars_td3bc" and e["seed"] == first_seed), None
    )
    acting = {"candidates": cfg.candidates, "refine_iters": cfg.refine_iters}
    if cfg.flip_average and cfg.candidates and cfg.critic == "grasp_map":
        acting["flip_average"] = True
    pretrained = (
        write_pretrained(results_dir, runs.enc_dir, Path(mars0["dir"]), acting) if mars0 else {}
    )
    diagnostics, skipped = first_seed_diagnostics(
        runs.evals, first_seed, runs.encoded, cfg.candidates
    )
    probe = read_json_dict(runs.probe_dir / "probe.json", "encoder probe")
    first_info = read_json_dict(Path(runs.evals[0]["eval"]) / "eval_info.json")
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
        "goal": goal_check(methods),
        "training": training_costs(pile_methods(methods), runs.enc_dir),
        "ablation": {
            v: {k: a[k] for k in ("recon_error_cm", "latent_delta_spearman")}
            for v, a in ablation.items()
        },
        "dataset": dataset_stats(runs.data_dir),
        "encoder_probe": {k: probe.get(k) for k in ("trained_xy_error_m", "random_xy_error_m")},
        "diagnostics_first_seed": diagnostics,
        "diagnostics_skipped": skipped,
        "gates_first_seed": gate_checks(diagnostics),
        "pretrained_mb": pretrained,
        "pretrained_acting": acting if mars0 else {},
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


def _name(methods: dict, m: str) -> str:
    """A method's label as summary.json recorded it (its settings named), else the static one."""
    return methods[m]["label"] if m in methods else label(m)


PILE_ORDER = (
    "mars_td3bc",
    "mars_td3bc_actor",
    "mars_td3bc_paper",
    "mars_td3bc_gf",
    *BASELINE_METHODS,
    *ABLATION_METHODS,
    *LEROBOT_METHODS,
    "oracle",
    "random_data",
    "random",
)
"""The results table's order: the headline and its own variants, what it must lead, then the
ceiling and the floors; anything else after them."""


def _order(methods: dict) -> list[str]:
    first = [*PILE_ORDER, *(m + PACKED for m in PILE_ORDER)]
    seen = [m for m in first if m in methods]
    return seen + [m for m in methods if m not in seen]


def _main_table(methods: dict) -> str:
    rows = []
    for m in _order(methods):
        r = methods[m]
        rows.append(
            [
                r["label"],
                len(set(r["seeds"])) if r["seeds"][0] is not None else "-",
                r["rounds"],
                _fmt(r["gsr"]),
                _fmt(r["dr"]),
                _fmt(r["msr"]),
                _fmt(r.get("mean_jerk_m_s3"), 1),
                _fmt(r.get("time_per_object_s"), 1),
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


def _target(c: dict) -> str:
    t = c["target"]
    if t is None:
        return "-"
    if c["kind"] == "lead":
        return f"≥ {t:+.2f}"
    # a target derived from another row (the oracle's MSR) gets the values' 3 decimals
    return f"≥ {t:.3f}" if c.get("reference") else f"≥ {t:.2f}"


def _met(c: dict) -> str:
    if c["met"] is None:
        return "not evaluated"
    return "yes" if c["met"] else f"no (short by {c['short_by']:.3f})"


def _goal_table(goal: dict) -> str:
    rows = []
    for c in goal["conditions"]:
        v = c["value"]
        value = "-" if v is None else (f"{v:+.3f}" if c["kind"] == "lead" else f"{v:.3f}")
        rows.append([c["condition"], value, _target(c), _met(c)])
    return markdown_table(["condition", "value", "target", "met?"], rows)


def _lerobot_leads_md(goal: dict, methods: dict) -> list[str]:
    """The headline's GSR and DR leads over each lerobot row, said plainly (they are part of
    the lead conditions above, whose reference is only the best of all)."""
    by = {c["key"]: c for c in (goal or {}).get("conditions", [])}
    rows = [m for m in LEROBOT_METHODS if m in by.get("lead_gsr", {}).get("leads", {})]
    if not rows:
        return []
    parts = []
    for m in rows:
        g, d = by["lead_gsr"]["leads"][m], by["lead_dr"]["leads"].get(m)
        dr = f", DR {d:+.3f}" if d is not None else ""
        parts.append(f"{_name(methods, m)} GSR {g:+.3f}{dr}")
    met = all(by[k]["leads"][m] >= MARGIN - 1e-12 for k in ("lead_gsr", "lead_dr") for m in rows)
    verdict = "leads every one by ≥ 0.10" if met else "does **not** lead every one by ≥ 0.10"
    return [f"Against lerobot's own policies the headline {verdict}: " + "; ".join(parts) + ".", ""]


def _verdict(goal: dict) -> str:
    """One line: met, or which conditions fail (by how much) and which were not evaluated."""
    if not goal:
        return "Goal met: **no** (the headline MARS-TD3-BC was not evaluated)."
    cs = goal["conditions"]
    if goal["met"]:
        return f"Goal met: **yes** (all {len(cs)} conditions)."
    failed = [c for c in cs if c["met"] is False]
    missing = [c for c in cs if c["met"] is None]
    parts = []
    if failed:
        short = "; ".join(f"{c['condition']}: short by {c['short_by']:.3f}" for c in failed)
        parts.append(f"{len(failed)} of {len(cs)} conditions not met ({short})")
    if missing:
        parts.append(f"{len(missing)} not evaluated ({'; '.join(c['condition'] for c in missing)})")
    return f"Goal met: **no**: {', and '.join(parts)}."


def _recipe(c: dict) -> str:
    """The recording policy's picks, from the run's config (``.get``: a summary.json of an
    older run lacks these fields)."""
    pick = c.get("pick", "depth")
    jitter = f"{float(c.get('pick_jitter_m', 0.0)) * 100:g} cm"
    return {
        "mix": f"mixed picks: {float(c.get('uniform_fraction', 0.0)):.0%} of the interactions "
        "pick uniformly over the workspace, the others pick a depth pixel above the table with "
        f"{jitter} (std) xy jitter, so the data hold misses near and far from objects",
        "depth": f"depth-pixel picks with {jitter} (std) xy jitter",
        "uniform": "uniform picks over the workspace",
    }.get(pick, f"pick={pick}")


def _changes(c: dict) -> dict[str, str]:
    """What each row of "what each change buys" is, in one sentence, from the run's config."""
    critic = CRITIC_NAMES.get(c.get("critic"), f"{c.get('critic')} critic")
    gamma = float(c.get("discount", 0.99))
    k, r = c.get("candidates", 0), c.get("refine_iters", 0)
    return {
        "mars_td3bc_paper": "The paper's configuration on the same data and MARS: sfujim's MLP "
        "critic over the state and the latent action, gamma 0.99 across the round, the actor's "
        "latent executed.",
        "mars_td3bc_actor": f"The headline's trained folder (its {critic}, gamma {gamma:g} per "
        "interaction), acting with the actor's latent alone: what the critic and the "
        "per-interaction target change, without selection.",
        "mars_td3bc": "The same folder, executing the critic's best of the actor's latent and "
        f"{k} latents drawn from MARS's prior, after {r} cross-entropy refinement rounds: what "
        "selection adds.",
        "random_data": f"The policy that recorded the training data ({_recipe(c)}); no learning.",
        "random": "A depth-pixel pick in every interaction, no jitter (the paper-faithful "
        "pipeline's recording policy); no learning.",
    }


def _changes_table(methods: dict, config: dict) -> str:
    what = _changes(config)
    rows = [
        [methods[m]["label"], what[m], *(_fmt(methods[m][k]) for k in METRICS)]
        for m in CHANGE_METHODS
        if m in methods
    ]
    return markdown_table(["row", "what differs", "GSR", "DR", "MSR"], rows)


def _gate_cell(g: dict | None, extra: str = "") -> str:
    if g is None:
        return "-"
    if g["met"] is None:
        return f"{g['value']:.3f} (n/a{extra})"
    return f"{g['value']:.3f} ({'met' if g['met'] else 'not met'}{extra})"


def _gates_table(gates: dict, methods: dict, diagnostics: dict) -> str:
    rows = []
    for m, g in gates.items():
        n = g.get("near_object_interactions")
        k = diagnostics.get(m, {}).get("candidates_ranked")
        rows.append(
            [
                _name(methods, m),
                _gate_cell(g.get("critic_auc")),
                _gate_cell(g.get("critic_auc_near_object"), f"; n = {n}" if n is not None else ""),
                _gate_cell(g.get("policy_within_1_5cm")),
                _gate_cell(g.get("candidates_within_1_5cm")),
                _gate_cell(g.get("candidate_ranking_auc")),
                "-" if k is None else k,
            ]
        )
    header = [
        "policy (first seed)",
        *(f"{name} (≥ {target:.2f})" for _, name, target in GATES),
        "candidates ranked",
    ]
    return markdown_table(header, rows)


def _diagnostics_table(diagnostics: dict, methods: dict) -> str:
    def num(d: dict, k: str, nd: int = 3) -> str:
        return f"{d[k]:.{nd}f}" if d.get(k) is not None else "-"

    rows = []
    for m, d in diagnostics.items():
        near = d.get("nearest_object_xy_cm") or {}
        rows.append(
            [
                _name(methods, m),
                f"{num(d, 'critic_auc')} / {num(d, 'critic_advantage_auc')}",
                f"{num(d, 'grasp_point_error_cm', 1)} "
                f"({num(d, 'grasp_point_error_constant_cm', 1)})",
                " / ".join(num(near, k, 1) for k in ("policy", "recorded", "constant")),
                num(d, "actor_saturated"),
                num(d, "bc_target_clipped"),
                num(d, "decoder_state_sensitivity_cm", 1),
                num(near, "prior_samples", 1),
            ]
        )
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


def _setup_md(c: dict, d: dict) -> list[str]:
    """The setup bullets: the data recipe, the critic, gamma and the selection, from the run's
    recorded config (``.get``: a summary.json of an older run lacks the newer fields)."""
    recipe = _recipe(c)
    critic = {
        "grasp_map": "the grasp-map critic: a small CNN on a crop of a top-down heightmap "
        "(reprojected from the depth image) centred on the decoded grasp point, plus sfujim's "
        "MLP over the state and the action",
        "mlp": "sfujim's MLP critic over the state and the action (the paper's)",
    }.get(c.get("critic"), f"critic {c.get('critic')}")
    gamma = float(c.get("discount", 0.99))
    gamma_md = f"gamma {gamma:g} per interaction" + (
        " (each interaction's own reward: a grasp's value is its outcome)" if gamma == 0 else ""
    )
    k, r = c.get("candidates", 0), c.get("refine_iters", 0)
    selection = (
        f"act by ranking the actor's latent and {k} latents drawn from MARS's prior with the "
        f"critic (min of the twin Q), then {r} cross-entropy refinement rounds (draw {k} more "
        "from a Gaussian fitted to the best so far, keep the best of all)"
        + (
            "; each candidate's crop value is the mean over the crop's four mirror images"
            if c.get("flip_average")
            else ""
        )
        if k
        else "act with the actor's latent alone"
    )
    paper = (
        " The paper-faithful row trains MARS-TD3-BC on the same data and MARS with sfujim's MLP "
        "critic and gamma 0.99, and acts with the actor alone."
        if c.get("paper_row")
        else ""
    )
    layouts = "pile and packed layouts" if c.get("packed") else "pile"
    return [
        f"- Dataset: {d['rounds']} random-policy rounds ({recipe}; smooth waypoint noise; "
        f"pile of 6 training objects, 6 interactions per round): {d['frames']:,} frames, "
        f"{d['attempts']:,} grasp attempts, {d['successes']:,} successes (the recording policy's "
        f"GSR {d['gsr']:.3f}), {d['mb']:.0f} MB.",
        f"- Encoder: {c['encoder_steps']} steps; probe below. MARS: {c['mars_steps']} steps, "
        f"encoder condition `{c['mars_encoder_states']}`. TD3-BC: {c['td3bc_steps']} steps, batch "
        f"128, alpha {c['alpha']}. Training seeds {c['seeds']} (MARS and TD3-BC alike).",
        f"- Sequence policies (MARS-TD3-BC on every latent space, multistep TD3-BC): {critic}; "
        f"{gamma_md}. The single-step baselines (vanilla, dense, frameskip) keep sfujim's MLP "
        "critic and gamma 0.99.",
        f"- Acting: MARS-TD3-BC and its ablations {selection}.{paper}",
        *_lerobot_setup_md(c),
        f"- Evaluation: {c['rounds']} rounds of 6 test objects per layout ({layouts}), "
        f"{_scenes_md(c)}, observation every 16 waypoints.",
    ]


def _lerobot_setup_md(c: dict) -> list[str]:
    """The setup line of the lerobot baselines (none in a run without them)."""
    names = c.get("lerobot_baselines") or []
    if not names:
        return []
    from grasp_mars.experiments.lerobot_stages import LEROBOT_BASELINES

    steps = {"act": c["act_steps"], "diffusion": c["diffusion_steps"]}
    runs = ", ".join(f"{label(n)} {steps[LEROBOT_BASELINES[n][0]]:,} steps" for n in names)
    return [
        "- lerobot's own chunking policies, trained by `lerobot-train` (lerobot 0.4.4's code, "
        "sized to 2 CPU cores, no pretrained weights) on the dataset exported by "
        "`grasp-mars-export-lerobot` (one episode per interaction; the fresh depth as a 64×64 "
        "image, the hand position and gripper as state, the 3-d hand targets as actions): "
        f"{runs}, batch {c['lerobot_batch_size']}, training seed {c['lerobot_seed']}, "
        "evaluated on every evaluation seed. ACT: 16-step chunks, 2 encoder layers of width "
        "256; Diffusion Policy: one observation, a 16-step horizon, U-Net 128-256-512. Each "
        "acts on the fresh observation alone, its 16-step chunk executed as one sequence."
        + (
            " The heightmap-view rows see the 48 × 48 top-down heightmap reprojected from the "
            "fresh depth (the grasp-map critic's view) instead of the depth image."
            if any(LEROBOT_BASELINES[n][2] == "heightmap" for n in names)
            else ""
        )
    ]


def _per_seed_scenes(c: dict) -> bool:
    """Whether the run's training seeds met scenes of their own (a summary written before
    ``eval_scenes`` existed shared one seed)."""
    return c.get("eval_scenes", "shared") != "shared" and len(c["seeds"]) > 1


def _scripted_spread_md(c: dict, methods: dict | None = None) -> list[str]:
    """With per-seed scenes, what a scripted row's ± is (it has no training seeds), and a
    lerobot row's (one training seed on every seed's scenes)."""
    if not _per_seed_scenes(c):
        return []
    lerobot = any(m in (methods or {}) for m in LEROBOT_METHODS)
    rows = "The scripted rows (no training seeds)" + (
        " and the lerobot rows (one training seed)" if lerobot else ""
    )
    return [f"{rows}: mean ± std over the evaluation seeds.", ""]


def _scenes_md(c: dict) -> str:
    """Which evaluation scenes the run's policies met (``eval_scenes``)."""
    first = int(c["eval_seed"])
    if not _per_seed_scenes(c):
        return f"evaluation seed {first} (the same scenes for every method)"
    last = first + len(c["seeds"]) - 1
    return (
        f"evaluation seeds {first}..{last}, one per training seed in order (every method meets "
        f"the same scenes: the j-th training seed's policies, and the scripted policies "
        f"averaged over all {len(c['seeds'])}, on seed {first} + j), so a mean pools "
        f"{int(c['rounds']) * len(c['seeds'])} scenes"
    )


def _wall_table(wall: dict, dataset: dict) -> str:
    names = {
        "dataset": "dataset (inside grasp-mars-reproduce)",
        "encoder": "encoder training, encoding, probe",
        "mars": "MARS training (all variants and seeds)",
        "mars_analysis": "MARS analyses",
        "td3bc": "TD3-BC training (all policies and seeds)",
        "lerobot_export": "export for lerobot (grasp-mars-export-lerobot)",
        "lerobot_train": "lerobot-train (ACT, Diffusion Policy)",
        "evaluate": "evaluations",
        "last_run_total": "sum of completed grasp-mars-reproduce runs",
    }
    rows = [[names.get(k, k), f"{v / 60:.1f}"] for k, v in wall.items()]
    rows.insert(
        0, ["dataset generation (generate_stats.json)", f"{dataset['generate_wall_s'] / 60:.1f}"]
    )
    return markdown_table(["stage", "wall (min)"], rows)


def _training_md(training: dict | None, methods: dict) -> list[str]:
    """The training cost of each trained row, per training seed (none in an older summary)."""
    if not training or not training.get("rows"):
        return []
    rows = []
    for m in _order(methods):
        t = training["rows"].get(m)
        if t is None:
            continue
        p = t.get("parameters")
        mars = t.get("mars_wall_min")
        rows.append(
            [
                _name(methods, m),
                t["trained_by"],
                t["data"],
                f"{t['steps']:,} × {t['batch_size']}",
                f"{t['epochs']:.1f}" if t.get("epochs") is not None else "-",
                f"{p / 1e6:.1f} M" if p else "-",
                _fmt(t["wall_min"], 1)
                if len(t["wall_min"]["per_seed"]) > 1
                else f"{t['wall_min']['mean']:.1f}",
                _fmt(mars, 1) if mars else "-",
            ]
        )
    enc = training.get("encoder_wall_min")
    enc_md = (
        f" Every grasp-mars-train row also reads the depth encoder, trained once for all of "
        f"them in {enc:.1f} min."
        if enc
        else ""
    )
    header = ["method", "trained by", "data", "steps × batch", "epochs", "parameters",
              "wall (min)", "+ its MARS (min)"]  # fmt: skip
    return [
        "## Training cost (mean ± std over training seeds, pile rows)",
        "",
        "Wall time of each row's own training on this machine, per training seed; the "
        "lerobot rows train their own ResNet-18 image encoder from scratch and run one "
        f"training seed.{enc_md}",
        "",
        markdown_table(header, rows),
    ]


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
    pile, packed = pile_methods(methods), packed_methods(methods)
    diagnostics = summary["diagnostics_first_seed"]
    gates = gate_checks(diagnostics)
    skipped = summary.get("diagnostics_skipped", {})
    results = c["results_dir"]
    n_diag = next(iter(diagnostics.values())).get("held_out_interactions") if diagnostics else 0
    hw = summary["hardware"]
    vers = ", ".join(f"{k} {v}" for k, v in summary["versions"].items())
    pre = summary["pretrained_mb"]
    acting = summary.get("pretrained_acting") or {}
    acting_md = (
        f" Its `config.json` carries the headline's acting settings (candidates "
        f"{acting.get('candidates')}, refine_iters {acting.get('refine_iters')}), so the folder "
        "alone acts as the headline row."
        if acting
        else ""
    )
    pre_md = (
        "\n".join(f"- `{results}/pretrained/{k}/` ({v} MB)" for k, v in pre.items())
        if "skipped" not in pre
        else f"not copied: {pre['skipped']}"
    )
    not_diagnosed = "; ".join(f"{_name(methods, m)} ({why})" for m, why in skipped.items())
    skipped_md = [f"Not diagnosed: {not_diagnosed}", ""] if skipped else []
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
    packed_md = (
        [
            "## Packed layout (mean ± std over training seeds)",
            "",
            "The same policies on tightly packed scenes of the test objects (goal: the headline's "
            f"GSR ≥ {GOAL_PACKED:.2f}).",
            "",
            _main_table(packed),
            "![comparison, packed](figures/comparison_packed.png)",
            "",
        ]
        if packed
        else []
    )
    changes = [m for m in CHANGE_METHODS if m in methods]
    changes_md = (
        [
            "## What each change buys (mean ± std over training seeds, pile)",
            "",
            "From the paper's configuration to the headline, one change per row, with the "
            "random policies for reference.",
            "",
            _changes_table(methods, c),
        ]
        if changes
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
        *_setup_md(c, d),
        "",
        "## Results on the pile (mean ± std over training seeds)",
        "",
        *_scripted_spread_md(c, pile),
        _main_table(pile),
        "![comparison](figures/comparison.png)",
        "",
        *packed_md,
        "## Goal check",
        "",
        f"Goal (the headline MARS-TD3-BC, means over training seeds): GSR and DR ≥ 0.90 on the "
        f"pile, GSR ≥ {GOAL_PACKED:.2f} on the packed layout, MSR ≥ the oracle's − 0.03 and "
        "≥ 0.10 above the best single-step baseline (vanilla, dense, frameskip TD3-BC), GSR and "
        "DR ≥ 0.10 ahead of every baseline (vanilla, multistep, dense, frameskip TD3-BC, "
        "lerobot's ACT and Diffusion Policy) and ablation (no v, no dynamics, plain c-VAE) "
        "that ran. The paper-faithful and actor-alone "
        "rows are the headline's method without its changes: they are in the next table, not in "
        "this comparison.",
        "",
        *([_goal_table(goal)] if goal else []),
        _verdict(goal),
        "",
        *_lerobot_leads_md(goal, pile),
        *changes_md,
        *_training_md(summary.get("training"), pile),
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
        "## Held-out gates",
        "",
        f"The grasp issue's gates on the {n_diag} held-out interactions (the last 10 % of "
        "episodes, unseen in training), first seed. Critic AUC: how often min(Q1, Q2) of a "
        "recorded sequence ranks a successful grasp above a failed one; near-object AUC: the "
        "same over the interactions whose recorded grasp point lies within 2 cm (xy) of an "
        "object centre (n of them), where easy misses on the empty table cannot inflate it; "
        "policy grasp points: the share of the executed grasp points (waypoint 7, after "
        "selection) within 1.5 cm (xy) of an object centre; candidates: the same over all the "
        "candidates the policy chooses among, and how well the critic tells those on an object "
        "from the others (ranking AUC). The diagnostics rank the actor's latent and the "
        "candidates once, without the cross-entropy refinement the evaluation adds, so the "
        "executed-point share of a selecting row is that of its candidates' best, not of the "
        "refined latent. n/a: a class was empty. The single-step baselines are not diagnosed: "
        "their critics value one waypoint, not a grasp.",
        "",
        _gates_table(gates, methods, diagnostics) if gates else "(no policy diagnosed)\n",
        *skipped_md,
        "## Diagnostics on the held-out episodes",
        "",
        "Same interactions. Advantage AUC: the critic AUC after subtracting the mean Q of 16 "
        "other recorded sequences in that state, so only the action's value counts. Grasp point "
        "error: distance from the actor's grasp waypoint (waypoint 7) to the recorded one, over "
        "recorded successes (in brackets: always picking the training data's mean grasp point). "
        "Nearest object: xy distance from the actor's grasp point to the nearest object centre on "
        "the table (privileged state), for the policy, the recorded picks and the constant pick. "
        "Decoder state sensitivity: how far the decoded grasp point moves when the actor's "
        "latents are decoded in shuffled states (0 = MARS ignores the scene).",
        "",
        _diagnostics_table(diagnostics, methods),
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
        f"(the folder carries its encoder and MARS).{acting_md}",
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
