"""REPORT.md, rendered from ``summary.json`` alone (:mod:`~.summary` computes it).

One function per section (:data:`SECTIONS`), each from the summary to its markdown lines; the
results directory's hand-written ``analysis.md`` is the one other input. Re-render a report
from its summary with ``grasp-mars-report --summary=results/summary.json``.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from grasp_mars.experiments import report_tables as tables
from grasp_mars.experiments.aggregate import (
    CHANGE_METHODS,
    GOAL_PACKED,
    RANDOM,
    gate_checks,
    label,
)
from grasp_mars.experiments.methods import (
    LEROBOT_METHODS,
    METHODS,
    at,
    interval_methods,
    interval_words,
    packed_methods,
    pile_methods,
    unseen_methods,
)
from grasp_mars.io import UserError, markdown_table, read_json_dict, write_text_atomic


def _setup_md(c: dict, d: dict) -> list[str]:
    """The setup bullets: the data recipe, the critic, gamma and the selection, from the run's
    recorded config (``.get``: a summary.json of an older run lacks the newer fields)."""
    recipe = tables.recipe(c)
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
    m = c.get("map_proposals", 0)
    if m:
        selection += (
            f"; {m} more candidates are proposals at the best grasps of the critic's value maps "
            "(on objects, 2 cm apart), each the scripted grasp sequence to it encoded by MARS"
        )
    if (k or m) and c.get("failure_memory"):
        selection += (
            "; a candidate grasping within 3 cm of a failed grasp of the round ranks behind the "
            "others (failure memory)"
        )
    if (k or m) and "map_proposals" in c:  # runs since the support check came with them
        selection += (
            "; a grasp outside the data's support (beside the workspace, closing above 10 cm, "
            "or with no object within the open jaws' reach) ranks behind every grasp inside it"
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
        f"encoder condition `{c['mars_encoder_states']}`"
        + (f", KL weight {c['mars_kl_weight']:g}" if "mars_kl_weight" in c else "")
        + f". TD3-BC: {c['td3bc_steps']} steps, batch "
        f"128, alpha {c['alpha']}"
        + (
            f", a grasp-map trunk of {c['grasp_map_channels']} channels"
            if c.get("grasp_map_channels", 16) != 16
            else ""
        )
        + f". Training seeds {c['seeds']} (MARS and TD3-BC alike).",
        f"- Sequence policies (MARS-TD3-BC on every latent space, multistep TD3-BC): {critic}; "
        f"{gamma_md}. The single-step baselines (vanilla, dense, frameskip) keep sfujim's MLP "
        "critic and gamma 0.99.",
        f"- Acting: MARS-TD3-BC and its ablations {selection}.{paper}",
        *_any_interval_md(c),
        *_lerobot_setup_md(c),
        f"- Evaluation: {c['rounds']} rounds of 6 test objects per layout ({layouts}), "
        f"{_scenes_md(c)}, observation every 16 waypoints{_also(c)}.",
    ]


def _also(c: dict) -> str:
    """The other intervals every pile row was evaluated under, in words."""
    words = [interval_words(i) for i in c.get("eval_intervals") or []]
    return f" (the paper's protocol); every pile row also under {', '.join(words)}" if words else ""


def _any_interval_md(c: dict) -> list[str]:
    """The any-interval recipe's bullet (a run of the fixed protocol's recipe has none)."""
    if not c.get("any_interval"):
        return []
    mix = ", ".join(interval_words(i) for i in c.get("dataset_intervals") or [])
    seeds = int(c.get("comparison_seeds", len(c["seeds"])))
    return [
        f"- Intermittent control at any interval: the dataset's rounds are recorded under "
        f"{mix} (one drawn per round). Every learned policy reads the arm's own state (hand "
        "x, y, z, gripper width) beside the image embedding and outputs the gripper command "
        "with every waypoint. MARS and the sequence policies (MARS-TD3-BC, multistep TD3-BC) "
        "learn the recording policy's 16-waypoint plans and follow each decided plan across "
        "observations (`--policy.execution=follow`); the single-step ones decide at every "
        f"observation. The headline trains every seed; the other trained rows the first "
        f"{seeds} (`--comparison_seeds`).",
    ]


def _lerobot_setup_md(c: dict) -> list[str]:
    """The setup line of the lerobot baselines (none in a run without them)."""
    names = c.get("lerobot_baselines") or []
    if not names:
        return []
    steps = {"act": c["act_steps"], "diffusion": c["diffusion_steps"]}
    runs = ", ".join(f"{label(n)} {steps[METHODS[n].policy]:,} steps" for n in names)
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
            if any(METHODS[n].image == "heightmap" for n in names)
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
    n = int(c.get("comparison_seeds") or len(c["seeds"]))
    if n < len(c["seeds"]):
        few = f"seed {first}" if n == 1 else f"seeds {first}..{first + n - 1}"
        return (
            f"evaluation seeds {first}..{last}, one per training seed in order: the headline's "
            f"j-th training seed on seed {first} + j (a mean pools "
            f"{int(c['rounds']) * len(c['seeds'])} scenes), the oracle under other intervals "
            f"than the protocol's on all {len(c['seeds'])}, every other row on {few} (the "
            "comparison seeds'), so every comparison is on the same scenes"
        )
    return (
        f"evaluation seeds {first}..{last}, one per training seed in order (every method meets "
        f"the same scenes: the j-th training seed's policies, and the scripted policies "
        f"averaged over all {len(c['seeds'])}, on seed {first} + j), so a mean pools "
        f"{int(c['rounds']) * len(c['seeds'])} scenes"
    )


def _title(s: dict) -> list[str]:
    results = s["config"]["results_dir"]
    return [
        "# Reproducing the MARS paper's grasping comparison",
        "",
        "Generated by `grasp-mars-reproduce` (`make reproduce`) from the folders it trained and "
        "evaluated; every number below comes from the committed code. Figures are in "
        f"`{results}/figures/`, every aggregated number in `{results}/summary.json`.",
        "",
    ]


def _setup(s: dict) -> list[str]:
    return ["## Setup", "", *_setup_md(s["config"], s["dataset"]), ""]


def _pile(s: dict) -> list[str]:
    pile = pile_methods(s["methods"])
    return [
        "## Results on the pile (mean ± std over training seeds)",
        "",
        *_scripted_spread_md(s["config"], pile),
        tables.main_table(pile),
        "![comparison](figures/comparison.png)",
        "",
    ]


def _packed(s: dict) -> list[str]:
    packed = packed_methods(s["methods"])
    if not packed:
        return []
    return [
        "## Packed layout (mean ± std over training seeds)",
        "",
        "The same policies on tightly packed scenes of the test objects (goal: the headline's "
        f"GSR ≥ {GOAL_PACKED:.2f}).",
        "",
        tables.main_table(packed),
        "![comparison, packed](figures/comparison_packed.png)",
        "",
    ]


def _intervals(s: dict) -> list[str]:
    """One table per interval the run also evaluated every pile row under (eval_intervals)."""
    out: list[str] = []
    for interval in s["config"].get("eval_intervals") or []:
        rows = interval_methods(s["methods"], interval)
        if not rows:
            continue
        words = interval_words(interval)
        out += [
            f"## Results under intervals {words} (mean ± std over training seeds, pile)",
            "",
            f"Intermittent control: the next observation arrives after {words} waypoints, "
            "wherever the arm is (rendered with the arm in the scene and self-filtered); the "
            "same scenes as the pile table.",
            "",
            *_scripted_spread_md(s["config"], rows),
            tables.main_table(rows),
            f"![comparison, {words}](figures/comparison_{interval}.png)",
            "",
        ]
    return out


def _interval_goal(s: dict) -> list[str]:
    goal = s.get("interval_goal")
    if not goal:
        return []
    return [
        "## Goal check: intermittent control at any interval",
        "",
        "Goal (means over training seeds; the oracle over the evaluation seeds): the phase-aware "
        "oracle declutters ≥ 0.90 under U{1..16} and every 8 waypoints; the headline "
        "MARS-TD3-BC grasps and declutters ≥ 0.80 under U{1..16}, and under the fixed protocol "
        f"keeps GSR ≥ 0.88 on the pile, ≥ {GOAL_PACKED:.2f} packed and MSR within 0.03 of the "
        "oracle's; dense-observation TD3-BC grasps above vanilla TD3-BC under U{1..16}.",
        "",
        tables.goal_table(goal),
        tables.verdict(goal),
        "",
        *_dense_why(s),
        *tables.ordering_md(goal, s["methods"]),
    ]


def _unseen(s: dict) -> list[str]:
    """The rows evaluated on the unseen family (every layout and interval), one table."""
    rows = unseen_methods(s["methods"])
    if not rows:
        return []
    return [
        "## The unseen family (mean ± std over training seeds)",
        "",
        "A kind of shape no training set holds (the L shapes, `--scene.objects=unseen`), beside "
        "the test split: the headline, the oracle and the heightmap rule, on the pile and packed, "
        "under the protocol and U{1..16}.",
        "",
        tables.main_table(rows),
        "",
    ]


def _wrist_goal(s: dict) -> list[str]:
    goal = s.get("wrist_goal")
    if not goal:
        return []
    return [
        "## Goal check: the turning wrist",
        "",
        "Goal (means over training seeds, paired on the same scenes): the oracle grasps ≥ 0.95 of "
        "the test objects and ≥ 0.90 of the unseen family, both layouts, under the protocol and "
        "U{1..16}; the headline grasps and declutters ≥ 0.94 on the test pile and ≥ 0.92 packed, "
        "and grasps ≥ 0.85 of the unseen family, under both; it leads the heightmap rule by ≥ "
        "0.03 GSR on every split (seeds: the scene sets the lead rests on).",
        "",
        tables.goal_table(goal),
        tables.verdict(goal),
        "",
    ]


def _lerobot_train(s: dict) -> list[str]:
    """The headline trained by lerobot-train against its first seed (none without the row)."""
    check = s.get("lerobot_train")
    if not check:
        return []
    rows = [
        [interval_words(r["interval"]), f"{r['rounds']}",
         f"{r['headline_first_seed']['gsr']:.3f} / {r['headline_first_seed']['dr']:.3f}",
         f"{r['lerobot_train']['gsr']:.3f} / {r['lerobot_train']['dr']:.3f}",
         f"{r['gsr_diff']:+.3f} / {r['dr_diff']:+.3f}"]
        for r in check["rows"]
    ]  # fmt: skip
    verdict = "within" if check["met"] else "**outside**"
    return [
        "## MARS-TD3-BC trained by lerobot-train",
        "",
        "The headline's first training seed trained again by lerobot's own `lerobot-train` "
        "(on the dataset's chunk view, `grasp-mars-export-lerobot --view=chunks`, with the same "
        "MARS model, settings, steps and batch; lerobot's seeding, sampling and optimiser "
        "for the actor) and evaluated on the same scenes. Paired GSR difference "
        f"{verdict} the noise band ±{check['band']:.3f} of two 15-round evaluations (one scene "
        "set).",
        "",
        markdown_table(
            [
                "interval",
                "rounds",
                "grasp-mars-train GSR / DR",
                "lerobot-train GSR / DR",
                "difference",
            ],
            rows,
        ),  # fmt: skip
        "",
    ]


def _dense_why(s: dict) -> list[str]:
    """Where dense observation does not lead vanilla, the issue's alternative: the measured why
    (the single-step section), in one sentence with its figures; nothing without them."""
    conditions = (s.get("interval_goal") or {}).get("conditions") or []
    cond = next((c for c in conditions if c.get("key") == "dense_over_vanilla"), None)
    d = (s.get("single_step_first_seed") or {}).get(at("dense_td3bc", RANDOM))
    if cond is None or cond.get("met") is not False or not d:
        return []
    return [
        "Dense observation does not lead vanilla here; the goal's alternative is that the report "
        'shows why, in the section "Why the single-step baselines grasp so little": the dense '
        f"row's actor aims {d['target_error_cm']:.1f} cm from the recorded targets (staying put: "
        f"{d['target_step_cm']:.1f} cm), closes at {d['close_at_grasp']:.0%} of the recorded "
        f"grasps, and its rounds under U{{1..16}} end after {d['decisions_per_round']:.1f} "
        f"decisions, with {d['attempts']} grasp attempt{'' if d['attempts'] == 1 else 's'} in "
        f"{d['rounds']} rounds.",
        "",
    ]


def _study_rounds(s: dict) -> int:
    """Rounds per point of the studies (the first of a table's row's rounds)."""
    c = s["config"]
    return min(int(c.get("study_rounds") or c["rounds"]), int(c["rounds"]))


def _studies(s: dict) -> list[str]:
    st = s.get("studies") or {}
    out: list[str] = []
    if st.get("interval"):
        out += [
            "## Interval study (the paper's App. C.5)",
            "",
            "The first training seed's policies (the oracle: the first seed's scenes), "
            f"{_study_rounds(s)} rounds per point, under fixed intervals (an observation "
            "every c waypoints; c = 16 is the protocol, the arm parked) and random ones "
            "(U{1..c}).",
            "",
            tables.interval_study_table(st["interval"], s["methods"]),
            "![interval study](figures/interval_study.png)",
            "",
        ]
    if len(st.get("latent_dim") or {}) > 1:
        words = interval_words(st["latent_interval"])
        out += [
            "## Latent-dimension study (the paper's App. C.6)",
            "",
            f"MARS-TD3-BC of the first training seed on MARS latent spaces of each size, under "
            f"{words}, {_study_rounds(s)} rounds per point (the headline's own size: the first "
            "rounds of its row).",
            "",
            tables.latent_study_table(st["latent_dim"]),
            "![latent-dimension study](figures/latent_study.png)",
            "",
        ]
    return out


def _goal(s: dict) -> list[str]:
    goal = s["goal"]
    return [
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
        *([tables.goal_table(goal)] if goal else []),
        tables.verdict(goal),
        "",
        *tables.lerobot_leads_md(goal, pile_methods(s["methods"])),
    ]


def _changes_section(s: dict) -> list[str]:
    methods = s["methods"]
    if not any(m in methods for m in CHANGE_METHODS):
        return []
    return [
        "## What each change buys (mean ± std over training seeds, pile)",
        "",
        "From the paper's configuration to the headline, one change per row, with the "
        "random policies for reference.",
        "",
        tables.changes_table(methods, s["config"]),
    ]


def _training(s: dict) -> list[str]:
    return tables.training_md(s.get("training"), pile_methods(s["methods"]))


def _ablation(s: dict) -> list[str]:
    ablation = s["ablation"]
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
    return [
        "## Ablation of the latent space (mean ± std over seeds)",
        "",
        tables.ablation_table(ablation, s["methods"]),
        *tsne,
    ]


def _curves_and_paths(s: dict) -> list[str]:
    paths = (
        "![paths](figures/replay_paths.png)\n\nFull replays (first seed, every round): "
        f"`{s['config']['output_dir']}/eval_*/replays/round_NNN.rrd` (`rerun FILE.rrd`)."
        if s.get("replays")
        else "(no replays)"
    )
    return [
        "## Learning curves",
        "",
        "![TD3-BC](figures/learning_curves.png)",
        "",
        "![MARS](figures/mars_learning_curves.png)",
        "",
        "## Sample replay paths",
        "",
        paths,
        "",
    ]


def _gates(s: dict) -> list[str]:
    methods, diagnostics = s["methods"], s["diagnostics_first_seed"]
    gates = gate_checks(diagnostics)
    n_diag = next(iter(diagnostics.values())).get("held_out_interactions") if diagnostics else 0
    skipped = s.get("diagnostics_skipped", {})
    not_diagnosed = "; ".join(f"{tables.name(methods, m)} ({why})" for m, why in skipped.items())
    return [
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
        tables.gates_table(gates, methods, diagnostics) if gates else "(no policy diagnosed)\n",
        *([f"Not diagnosed: {not_diagnosed}", ""] if skipped else []),
    ]


def _diagnostics(s: dict) -> list[str]:
    return [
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
        tables.diagnostics_table(s["diagnostics_first_seed"], s["methods"]),
    ]


def _single_step(s: dict) -> list[str]:
    """Why the single-step baselines grasp what they grasp (none in an older summary)."""
    checks = s.get("single_step_first_seed") or {}
    if not checks:
        return []
    return [
        "## Why the single-step baselines grasp so little",
        "",
        "Each single-step row's first-seed actor on the decisions of its held-out episodes (a "
        "frame for vanilla and dense TD3-BC, an interaction's first waypoint for frameskip), "
        "beside how its evaluation rounds ended. Decisions per round: the observations it acted "
        "on; a round ends at its waypoint budget or at 30 s of sim time per object, whichever "
        "comes first. Closes at a recorded grasp: the share of the decisions where the recording "
        "closes the still-open gripper at which the actor commands closed too (n: how many); "
        "closes elsewhere: the same over the other open-gripper decisions; keeps closed: over "
        "the decisions where the recording keeps a closed gripper closed. Target error: median "
        "distance from the actor's hand target to the recorded one (in brackets, the distance "
        "from the hand to the recorded target: the error of staying put).",
        "",
        tables.single_step_table(checks, s["methods"]),
    ]


def _lerobot_points(s: dict) -> list[str]:
    """Where lerobot's policies put their grasp point (none in a summary without them)."""
    lp = s.get("lerobot_grasp_points") or {}
    if not lp.get("rows"):
        return []
    header = ["grasp points", "nearest object xy (cm)", "within 1.5 cm",
              "error to recorded successes (cm)", "xy spread over scenes (cm)"]  # fmt: skip
    keys = ("nearest_object_xy_cm", "within_1_5cm", "error_to_recorded_successes_cm",
            "xy_spread_cm")  # fmt: skip
    rows = [["recorded picks", *(f"{lp['recorded'][k]:.2f}" for k in keys)]]
    for m, r in lp["rows"].items():
        rows.append([tables.name(s["methods"], m), *(f"{r[k]:.2f}" for k in keys)])
    return [
        "## Where lerobot's policies grasp",
        "",
        f"The grasp point (waypoint 7) of each lerobot row's policy on the "
        f"{lp['held_out_interactions']} held-out interactions, from the depth image each "
        "recorded; the object positions are the privileged state, read here only. A spread "
        "near 0 is one constant pick, whatever the scene.",
        "",
        markdown_table(header, rows),
    ]


def _probe(s: dict) -> list[str]:
    return ["## Encoder probe", "", s["encoder_probe"].get("table_md", "")]


def _analysis(s: dict, analysis_md: str | None) -> list[str]:
    results = s["config"]["results_dir"]
    text = analysis_md if analysis_md is not None else f"(no {results}/analysis.md yet)\n"
    return ["## Analysis", "", text]


def _pretrained(s: dict) -> list[str]:
    results = s["config"]["results_dir"]
    pre = s["pretrained_mb"]
    acting = s.get("pretrained_acting") or {}
    acting_md = (
        " Its `config.json` carries the headline's acting settings ("
        + ", ".join(f"{k} {v}" for k, v in acting.items())
        + "), so the folder alone acts as the headline row."
        if acting
        else ""
    )
    pre_md = (
        "\n".join(f"- `{results}/pretrained/{k}/` ({v} MB)" for k, v in pre.items())
        if "skipped" not in pre
        else f"not copied: {pre['skipped']}"
    )
    return [
        "## Pretrained models",
        "",
        pre_md,
        "",
        "Re-evaluate without retraining: `grasp-mars-eval "
        f"--policy.path={results}/pretrained/mars_td3bc --output_dir=outputs/eval_pretrained` "
        f"(the folder carries its encoder and MARS).{acting_md}",
        "",
    ]


def _commands(s: dict) -> list[str]:
    return ["## Commands", "", *tables.commands_md(s["commands"], s["config"]["seeds"][0])]


def _hardware(s: dict) -> list[str]:
    hw = s["hardware"]
    vers = ", ".join(f"{k} {v}" for k, v in s["versions"].items())
    return [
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
        tables.wall_table(s["wall_s"], s["dataset"]),
    ]


SECTIONS = (
    _title, _setup, _pile, _packed, _intervals, _unseen, _goal, _interval_goal, _wrist_goal,
    _lerobot_train, _studies,
    _changes_section, _training, _ablation,
    _curves_and_paths, _gates, _diagnostics, _single_step, _lerobot_points, _probe, _analysis,
    _pretrained, _commands, _hardware,
)  # fmt: skip
"""REPORT.md's sections in order; each takes the summary (``_analysis`` also analysis.md)."""


def render(summary: dict, analysis_md: str | None = None) -> str:
    """REPORT.md from ``summary`` (summary.json as :func:`~.summary.summarize` writes it) and
    ``results/analysis.md``'s text (None: not written yet)."""
    lines: list[str] = []
    for section in SECTIONS:
        lines += section(summary, analysis_md) if section is _analysis else section(summary)
    return "\n".join(lines) + "\n"


@dataclass
class ReportConfig:
    """Render REPORT.md again from a summary.json (after editing the results' analysis.md)."""

    summary: str = "results/summary.json"
    """The summary.json grasp-mars-reproduce wrote."""
    analysis: str = ""
    """The hand-written analysis to include ('' = analysis.md beside the summary, if any)."""
    output: str = ""
    """Where to write the report ('' = REPORT.md beside the summary)."""
    overwrite: bool = False
    """Replace an existing report (the usual case: re-render results/REPORT.md)."""


def rerender(cfg: ReportConfig) -> str:
    """``cfg.output`` rendered from ``cfg.summary``; returns the markdown."""
    src = Path(cfg.summary)
    summary = read_json_dict(src, "summary")
    if not {"config", "methods", "dataset", "encoder_probe"} <= set(summary):
        raise UserError(f"{src} is not a summary.json of grasp-mars-reproduce")
    analysis = Path(cfg.analysis) if cfg.analysis else src.parent / "analysis.md"
    if cfg.analysis and not analysis.is_file():
        raise UserError(f"--analysis={analysis} does not exist")
    out = Path(cfg.output) if cfg.output else src.parent / "REPORT.md"
    if out.exists() and not cfg.overwrite:
        raise UserError(f"{out} exists; pass --overwrite=true to replace it, or another --output")
    text = render(summary, analysis.read_text() if analysis.is_file() else None)
    write_text_atomic(out, text)
    print(f"wrote {out}")
    return text
