"""The report's tables and formatting: each a function of ``summary.json``'s parts to markdown
(:mod:`~.report` puts them into sections).
"""

from __future__ import annotations

import math

from grasp_mars.experiments.aggregate import (
    CHANGE_METHODS,
    CRITIC_NAMES,
    GATES,
    MARGIN,
    METRICS,
    label,
)
from grasp_mars.experiments.methods import (
    LEROBOT_METHODS,
    METHODS,
    PACKED,
    interval_parts,
    interval_words,
)
from grasp_mars.io import markdown_table


def fmt(d: dict | None, nd: int = 3) -> str:
    if not d:
        return "-"
    return f"{d['mean']:.{nd}f} ± {d['std']:.{nd}f}"


def name(methods: dict, m: str) -> str:
    """A method's label as summary.json recorded it (its settings named), else the static one."""
    return methods[m]["label"] if m in methods else label(m)


def order(methods: dict) -> list[str]:
    """The table's order (:data:`~grasp_mars.experiments.methods.METHODS`'), pile rows before
    packed ones; rows not in the table after them."""
    first = [*METHODS, *(m + PACKED for m in METHODS)]
    seen = [m for m in first if m in methods]
    return seen + [m for m in methods if m not in seen]


def main_table(methods: dict) -> str:
    rows = []
    for m in order(methods):
        r = methods[m]
        rows.append(
            [
                r["label"],
                len(set(r["seeds"])) if r["seeds"][0] is not None else "-",
                r["rounds"],
                fmt(r["gsr"]),
                fmt(r["dr"]),
                fmt(r["msr"]),
                fmt(r.get("mean_jerk_m_s3"), 1),
                fmt(r.get("time_per_object_s"), 1),
            ]
        )
    return markdown_table(
        ["method", "seeds", "rounds", "GSR", "DR", "MSR", "jerk (m/s^3)", "s per object"], rows
    )


def ablation_table(ablation: dict, methods: dict) -> str:
    rows = []
    for v, a in ablation.items():
        r = methods.get("mars_td3bc" if v == "mars" else f"mars_td3bc_{v}")
        rows.append(
            [
                v,
                fmt(a["recon_error_cm"], 2),
                fmt(a["latent_delta_spearman"], 3),
                fmt(r["gsr"]) if r else "-",
                fmt(r["dr"]) if r else "-",
                fmt(r["msr"]) if r else "-",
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


def target(c: dict) -> str:
    t = c["target"]
    if t is None:
        return "-"
    if c["kind"] == "lead":
        return f"≥ {t:+.2f}"
    if c["kind"] == "positive":
        return "> 0"
    # a target derived from another row (the oracle's MSR) gets the values' 3 decimals
    return f"≥ {t:.3f}" if c.get("reference") else f"≥ {t:.2f}"


def met(c: dict) -> str:
    if c["met"] is None:
        return "not evaluated"
    if c["kind"] == "positive" and not c["met"]:
        return f"no ({c['value']:+.3f})"
    return "yes" if c["met"] else f"no (short by {c['short_by']:.3f})"


def goal_table(goal: dict) -> str:
    rows = []
    for c in goal["conditions"]:
        v = c["value"]
        value = "-" if v is None else (f"{v:+.3f}" if c["kind"] == "lead" else f"{v:.3f}")
        rows.append([c["condition"], value, target(c), met(c)])
    return markdown_table(["condition", "value", "target", "met?"], rows)


def lerobot_leads_md(goal: dict, methods: dict) -> list[str]:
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
        parts.append(f"{name(methods, m)} GSR {g:+.3f}{dr}")
    met = all(by[k]["leads"][m] >= MARGIN - 1e-12 for k in ("lead_gsr", "lead_dr") for m in rows)
    verdict = "leads every one by ≥ 0.10" if met else "does **not** lead every one by ≥ 0.10"
    return [f"Against lerobot's own policies the headline {verdict}: " + "; ".join(parts) + ".", ""]


NOISE = 0.035
"""A 15-round evaluation's noise on GSR and DR (the project's measured figure)."""


def ordering_md(goal: dict, methods: dict) -> list[str]:
    """The headline's lead over each compared row under U{1..16} (the paper's ordering), and
    what it says of v, the dynamics head and the selection, in words."""
    leads = goal.get("leads") or {}
    if not leads:
        return []
    rows = [
        [name(methods, m), f"{d['gsr']:+.3f}", f"{d['dr']:+.3f}", d.get("seeds", "-")]
        for m, d in leads.items()
    ]
    out = [
        "The paper's ordering under U{1..16}: the headline's lead over each row (positive: the "
        "headline grasps more), paired: the headline on the same scenes as the row (its first "
        "scene sets, as many as the row has).",
        "",
        markdown_table(["row", "GSR lead", "DR lead", "scene sets"], rows),
    ]
    words = []
    for m, what in (
        ("mars_td3bc_no_v", "the scale condition v"),
        ("mars_td3bc_no_dynamics", "the dynamics head"),
        ("mars_td3bc_plain_vae", "the scale condition v and the dynamics head together"),
        ("mars_td3bc_actor", "the critic's selection among candidates"),
    ):
        if m not in leads:
            continue
        g, n = leads[m]["gsr"], int(leads[m].get("seeds") or 1)
        # a paired difference of two evaluations has sqrt(2) x the noise of one, over n sets
        band = 2 * NOISE * math.sqrt(2 / n)
        sets = f"{n} scene set{'s' if n > 1 else ''}"
        if abs(g) <= band:
            verdict = f"no measurable effect (GSR lead {g:+.3f}, within ±{band:.3f} on {sets})"
        elif g > 0:
            verdict = f"helps (GSR lead {g:+.3f}, beyond ±{band:.3f} on {sets})"
        else:
            verdict = f"hurts (GSR lead {g:+.3f}, beyond ±{band:.3f} on {sets})"
        words.append(f"- {what[0].upper() + what[1:]}: {verdict}.")
    return [*out, *words, ""] if words else out


def interval_study_table(study: dict, methods: dict) -> str:
    """GSR / DR per row (lines) and interval (columns, fixed then random)."""
    intervals = list(dict.fromkeys(i for points in study.values() for i in points))
    intervals.sort(key=interval_parts)
    rows = []
    for m, points in study.items():
        cells = [
            f"{points[i]['gsr']:.2f} / {points[i]['dr']:.2f}" if i in points else "-"
            for i in intervals
        ]
        rows.append([name(methods, m), *cells])
    return markdown_table(["GSR / DR", *(interval_words(i) for i in intervals)], rows)


def latent_study_table(points: dict) -> str:
    rows = [[d, f"{p['gsr']:.3f}", f"{p['dr']:.3f}", f"{p['msr']:.3f}"] for d, p in points.items()]
    return markdown_table(["latent dimension", "GSR", "DR", "MSR"], rows)


def verdict(goal: dict) -> str:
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
        short = "; ".join(
            f"{c['condition']}: "
            + (f"{c['value']:+.3f}" if c["kind"] == "positive" else f"short by {c['short_by']:.3f}")
            for c in failed
        )
        parts.append(f"{len(failed)} of {len(cs)} conditions not met ({short})")
    if missing:
        parts.append(f"{len(missing)} not evaluated ({'; '.join(c['condition'] for c in missing)})")
    return f"Goal met: **no**: {', and '.join(parts)}."


def recipe(c: dict) -> str:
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


def changes(c: dict) -> dict[str, str]:
    """What each row of "what each change buys" is, in one sentence, from the run's config."""
    critic = CRITIC_NAMES.get(c.get("critic"), f"{c.get('critic')} critic")
    gamma = float(c.get("discount", 0.99))
    k, r = c.get("candidates", 0), c.get("refine_iters", 0)
    m = c.get("map_proposals", 0)
    maps = f" and {m} proposals at the best grasps of its value maps" if m else ""
    return {
        "mars_td3bc_paper": "The paper's configuration on the same data and MARS: sfujim's MLP "
        "critic over the state and the latent action, gamma 0.99 across the round, the actor's "
        "latent executed.",
        "mars_td3bc_actor": f"The headline's trained folder (its {critic}, gamma {gamma:g} per "
        "interaction), acting with the actor's latent alone: what the critic and the "
        "per-interaction target change, without selection.",
        "mars_td3bc": "The same folder, executing the critic's best of the actor's latent and "
        f"{k} latents drawn from MARS's prior{maps}, after {r} cross-entropy refinement rounds: "
        "what selection adds.",
        "random_data": f"The policy that recorded the training data ({recipe(c)}); no learning.",
        "random": "A depth-pixel pick in every interaction, no jitter (the paper-faithful "
        "pipeline's recording policy); no learning.",
    }


def changes_table(methods: dict, config: dict) -> str:
    what = changes(config)
    rows = [
        [methods[m]["label"], what[m], *(fmt(methods[m][k]) for k in METRICS)]
        for m in CHANGE_METHODS
        if m in methods
    ]
    return markdown_table(["row", "what differs", "GSR", "DR", "MSR"], rows)


def gate_cell(g: dict | None, extra: str = "") -> str:
    if g is None:
        return "-"
    if g["met"] is None:
        return f"{g['value']:.3f} (n/a{extra})"
    return f"{g['value']:.3f} ({'met' if g['met'] else 'not met'}{extra})"


def gates_table(gates: dict, methods: dict, diagnostics: dict) -> str:
    """One row per diagnosed policy, one column per gate of :data:`GATES` (the grasp-value
    ones only where some row has them: they need a grasp-map critic of issue 33's)."""
    keys = [
        (k, n, t) for k, n, t in GATES
        if not k.startswith("grasp_value") or any(k in g for g in gates.values())
    ]  # fmt: skip
    rows = []
    for m, g in gates.items():
        n = g.get("near_object_interactions")
        k = diagnostics.get(m, {}).get("candidates_ranked")
        near = f"; n = {n}" if n is not None else ""
        cells = [gate_cell(g.get(key), near if key == "critic_auc_near_object" else "")
                 for key, _, _ in keys]  # fmt: skip
        rows.append([name(methods, m), *cells, "-" if k is None else k])
    header = [
        "policy (first seed)",
        *(f"{label} (≥ {target:.2f})" for _, label, target in keys),
        "candidates ranked",
    ]
    return markdown_table(header, rows)


def _num(d: dict, k: str, nd: int = 3) -> str:
    """``d[k]`` with ``nd`` decimals, "-" where it is missing or None."""
    return f"{d[k]:.{nd}f}" if d.get(k) is not None else "-"


def diagnostics_table(diagnostics: dict, methods: dict) -> str:
    rows = []
    for m, d in diagnostics.items():
        near = d.get("nearest_object_xy_cm") or {}
        rows.append(
            [
                name(methods, m),
                f"{_num(d, 'critic_auc')} / {_num(d, 'critic_advantage_auc')}",
                f"{_num(d, 'grasp_point_error_cm', 1)} "
                f"({_num(d, 'grasp_point_error_constant_cm', 1)})",
                " / ".join(_num(near, k, 1) for k in ("policy", "recorded", "constant")),
                _num(d, "actor_saturated"),
                _num(d, "bc_target_clipped"),
                _num(d, "decoder_state_sensitivity_cm", 1),
                _num(near, "prior_samples", 1),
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


def single_step_table(checks: dict, methods: dict) -> str:
    rows = [
        [
            name(methods, m),
            _num(d, "decisions_per_round", 1),
            f"{_num(d, 'sim_s_per_round', 1)} / {_num(d, 'time_limit_s_per_round', 0)}",
            f"{d['attempts']} in {d['rounds']}",
            f"{_num(d, 'close_at_grasp')} ({d['grasp_moments']})",
            _num(d, "false_close"),
            _num(d, "keep_closed"),
            f"{_num(d, 'target_error_cm', 1)} ({_num(d, 'target_step_cm', 1)})",
        ]
        for m, d in checks.items()
    ]
    header = [
        "policy (first seed)",
        "decisions per round",
        "sim s per round / limit",
        "grasp attempts in rounds",
        "closes at a recorded grasp (n)",
        "closes elsewhere, open",
        "keeps closed, holding",
        "target error (staying put) (cm)",
    ]
    return markdown_table(header, rows)


def wall_table(wall: dict, dataset: dict) -> str:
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


def training_md(training: dict | None, methods: dict) -> list[str]:
    """The training cost of each trained row, per training seed (none in an older summary)."""
    if not training or not training.get("rows"):
        return []
    rows = []
    for m in order(methods):
        t = training["rows"].get(m)
        if t is None:
            continue
        p = t.get("parameters")
        mars = t.get("mars_wall_min")
        rows.append(
            [
                name(methods, m),
                t["trained_by"],
                t["data"],
                f"{t['steps']:,} × {t['batch_size']}",
                f"{t['epochs']:.1f}" if t.get("epochs") is not None else "-",
                f"{p / 1e6:.1f} M" if p else "-",
                fmt(t["wall_min"], 1)
                if len(t["wall_min"]["per_seed"]) > 1
                else f"{t['wall_min']['mean']:.1f}",
                fmt(mars, 1) if mars else "-",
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


def commands_md(commands: dict, first_seed) -> list[str]:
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


# ---- the sections: summary -> markdown lines ------------------------------------------------
