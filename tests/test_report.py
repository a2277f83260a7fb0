"""REPORT.md rendered from summary.json alone, section by section."""

from __future__ import annotations

import json
from pathlib import Path

from report_fixtures import (
    CFG,
    CONFIG,
    HEADLINE,
    MULTISTEP,
    SKIPPED,
    _row,
    _section,
    _summary,
)

from grasp_mars.experiments import aggregate, report


def test_render_puts_each_number_in_its_row(tmp_path):
    summary = _summary(tmp_path, [0.95, 0.93, 0.97], [0.80, 0.82, 0.78])
    summary["encoder_probe"]["table_md"] = "| probe |\n|---|\n"
    text = report.render(summary, analysis_md="We found X.\n")
    # pile table: label, seeds, rounds, GSR, DR, MSR, jerk, s per object
    assert _row(text, HEADLINE)[:6] == [HEADLINE, "3", "15", *["0.950 ± 0.020"] * 3]
    assert _row(text, MULTISTEP)[3] == "0.800 ± 0.020"
    assert _row(text, "oracle (privileged, ceiling)")[1:4] == ["-", "15", "1.000 ± 0.000"]
    assert _row(text, "MARS-TD3-BC, paper-faithful (MLP critic, gamma 0.99, actor alone)")[3] == (
        "0.240 ± 0.000"
    )
    # the headline comes first, then its actor alone, the baseline, the oracle, the floors
    pile = _section(text, "Results on the pile")
    actor = aggregate.label("mars_td3bc_actor", CONFIG)
    order = [f"| {HEADLINE} |", f"| {actor} |", f"| {MULTISTEP} |", "| oracle", "| random"]
    assert [pile.index(x) for x in order] == sorted(pile.index(x) for x in order)
    assert "(packed)" not in pile  # the packed layout has its own table
    packed = _section(text, "Packed layout")
    assert _row(text, f"{HEADLINE} (packed)", "Packed layout")[3] == "0.850 ± 0.020"
    assert _row(text, "oracle (privileged, ceiling) (packed)", "Packed layout")[3] == (
        "0.970 ± 0.000"
    )
    assert len([ln for ln in packed.splitlines() if ln.startswith("| ")]) == 3  # header, 2 rows
    abl = ["1.30 ± 0.07", "0.150 ± 0.071", "0.950 ± 0.020"]
    assert _row(text, "mars", "Ablation")[1:4] == abl
    # the goal: met on the pile and over multistep TD3-BC; the packed layout 0.85 meets 0.85
    assert _row(text, "GSR on the pile", "Goal check")[1:] == ["0.950", "≥ 0.90", "yes"]
    assert _row(text, "GSR on the packed layout", "Goal check")[1:] == ["0.850", "≥ 0.85", "yes"]
    lead = _row(text, f"GSR lead over the best baseline or ablation, {MULTISTEP} at 0.800", "Goal")
    assert lead[1:] == ["+0.150", "≥ +0.10", "yes"]
    # MSR 0.95 against the oracle's 0.70; no single-step baseline ran
    assert _row(text, "MSR lead over the best single-step baseline (none run)", "Goal")[1:] == (
        ["-", "≥ +0.10", "not evaluated"]
    )
    assert "Goal met: **no**: 1 not evaluated (MSR lead over the best single-step" in text
    # what each change buys: the paper row, the actor alone, the headline, the random policies
    changes = _section(text, "What each change buys")
    assert _row(text, "MARS-TD3-BC (grasp-map critic, gamma 0), actor alone", "What")[2:] == [
        "0.400 ± 0.000",
        "0.400 ± 0.000",
        "0.600 ± 0.000",
    ]
    assert changes.index("paper-faithful") < changes.index("actor alone") < changes.index(HEADLINE)
    # gates and diagnostics: the diagnosed policy's rows, the skipped one listed with its reason
    assert _row(text, HEADLINE, "Held-out gates")[1:] == [
        "0.612 (not met)",
        "0.550 (not met; n = 30)",
        "0.920 (met)",
        "0.350 (not met)",
        "0.860 (met)",
        "64",
    ]
    diag = _row(text, HEADLINE, "Diagnostics")
    assert diag[1:8] == [
        "0.612 / 0.534",
        "4.8 (4.9)",
        "4.8 / 1.7 / 4.9",
        "0.125",
        "0.031",
        "0.4",
        "3.3",
    ]
    assert "42 held-out interactions" in text and "without the cross-entropy refinement" in text
    assert f"Not diagnosed: {MULTISTEP} ({SKIPPED})" in text
    # setup from the recorded config, inputs passed through
    assert "alpha 10.0" in text and "Training seeds [0, 1, 2]" in text
    assert "12 random-policy rounds" in text and "1,234 frames" in text
    setup = _section(text, "Setup")
    assert "30% of the interactions pick uniformly" in setup and "1 cm (std) xy jitter" in setup
    assert "the grasp-map critic" in setup and "gamma 0 per interaction" in setup
    assert f"{CFG.candidates} latents drawn from MARS's prior" in setup
    assert f"then {CFG.refine_iters} cross-entropy refinement rounds" in setup
    assert "We found X." in text and "| probe |" in text
    assert "not copied: 25.0 MB > 20.0 MB" in text
    assert "(no replays)" in text


def test_render_says_when_the_goal_is_not_met_and_folds_other_seeds(tmp_path):
    summary = _summary(tmp_path, [0.50] * 3, [0.10] * 3)
    summary["diagnostics_skipped"] = {}
    text = report.render(summary)
    assert _row(text, "GSR on the pile", "Goal check")[1:] == [
        "0.500",
        "≥ 0.90",
        "no (short by 0.400)",
    ]
    lead = _row(text, f"GSR lead over the best baseline or ablation, {MULTISTEP} at 0.100", "Goal")
    assert lead[1:] == ["+0.400", "≥ +0.10", "yes"]
    assert "Goal met: **no**: 4 of 7 conditions not met (GSR on the pile: short by 0.400; " in text
    assert "Not diagnosed" not in text
    assert "(no results/analysis.md yet)" in text
    # the reproduce line, the shared stages and the first seed in full, the others folded
    commands = text[text.index("## Commands") :]
    assert "grasp-mars-reproduce --dataset_rounds=12 --alpha=10.0\n" in commands
    details = commands.index("<details><summary>training seeds 1, 2 (2 commands)</summary>")
    assert commands.index("# shared stages\ngrasp-mars-generate --rounds=12") < details
    assert commands.index("# training seed 0\ngrasp-mars-train --seed=0") < details
    assert details < commands.index("# training seed 1\ngrasp-mars-train --seed=1")
    assert details < commands.index("# training seed 2\ngrasp-mars-train --seed=2")


def test_render_survives_a_summary_without_goal_or_diagnostics(tmp_path):
    summary = _summary(tmp_path, [0.5], [0.1])
    summary["goal"] = {}
    summary["diagnostics_first_seed"] = {"mars_td3bc": {"held_out_interactions": 3}}
    text = report.render(summary)
    assert "Goal met: **no** (the headline MARS-TD3-BC was not evaluated)." in text
    assert _row(text, HEADLINE, "Held-out gates")[1:] == ["-"] * 5 + ["-"]


def test_the_committed_report_is_its_summary_rendered():
    """results/REPORT.md is results/summary.json and results/analysis.md rendered: edit
    analysis.md, then run grasp-mars-report --overwrite=true."""
    root = Path(__file__).resolve().parents[1] / "results"
    summary = json.loads((root / "summary.json").read_text())
    text = report.render(summary, (root / "analysis.md").read_text())
    assert text == (root / "REPORT.md").read_text()


def test_grasp_mars_report_renders_a_summary_and_never_overwrites_silently(tmp_path, capsys):
    from grasp_mars.cli import report as report_cli

    summary = _summary(tmp_path, [0.95, 0.93, 0.97], [0.80, 0.82, 0.78])
    src = tmp_path / "run" / "summary.json"
    src.parent.mkdir()
    src.write_text(json.dumps(summary))
    (src.parent / "analysis.md").write_text("We found X.\n")
    assert report_cli.main([f"--summary={src}"]) == 0
    out = src.parent / "REPORT.md"
    assert out.read_text() == report.render(summary, "We found X.\n")
    out.write_text("kept")
    assert report_cli.main([f"--summary={src}"]) == 2
    assert "exists; pass --overwrite=true" in capsys.readouterr().err
    assert out.read_text() == "kept"
    assert report_cli.main([f"--summary={src}", "--overwrite=true"]) == 0
    assert "We found X." in out.read_text()
    bad = tmp_path / "bad.json"
    bad.write_text('{"methods": {}}')
    assert report_cli.main([f"--summary={bad}", f"--output={tmp_path / 'R.md'}"]) == 2
    assert "is not a summary.json of grasp-mars-reproduce" in capsys.readouterr().err
    assert not (tmp_path / "R.md").exists()


def test_render_explains_the_single_step_rows_with_their_measurements(tmp_path):
    """The single-step section shows each checked row's decisions, sim time against the limit,
    attempts, gripper shares and target error; a summary without the checks has no section."""
    summary = _summary(tmp_path, [0.5], [0.1])
    assert "Why the single-step baselines" not in report.render(summary)
    summary["single_step_first_seed"] = {
        "td3bc": {
            "decisions_per_round": 12.0, "sim_s_per_round": 4.3, "time_limit_s_per_round": 180.0,
            "attempts": 1, "rounds": 15, "close_at_grasp": 0.342, "grasp_moments": 272,
            "false_close": 0.051, "keep_closed": 0.807, "target_error_cm": 15.3,
            "target_step_cm": 5.4,
        }
    }  # fmt: skip
    row = _row(report.render(summary), "TD3-BC (vanilla)", "Why the single-step baselines")
    assert row[1:] == ["12.0", "4.3 / 180", "1 in 15", "0.342 (272)", "0.051", "0.807",
                       "15.3 (5.4)"]  # fmt: skip


def test_an_unmet_dense_condition_points_to_its_measured_why(tmp_path):
    """Where dense TD3-BC does not lead vanilla under U{1..16}, the goal check says so and
    gives the dense row's measured why; with the condition met, or without the checks, no such
    sentence."""
    summary = _summary(tmp_path, [0.5], [0.1])
    dense = {
        "target_error_cm": 15.3, "target_step_cm": 5.4, "close_at_grasp": 0.342,
        "decisions_per_round": 18.3, "attempts": 1, "rounds": 15,
    }  # fmt: skip
    cond = {"key": "dense_over_vanilla", "condition": "dense lead", "kind": "positive",
            "value": 0.0, "target": 0.0, "met": False, "short_by": 0.0}  # fmt: skip
    summary["interval_goal"] = {"method": HEADLINE, "label": HEADLINE, "conditions": [cond],
                                "met": False, "leads": []}  # fmt: skip
    summary["single_step_first_seed"] = {"dense_td3bc@random16": dense}
    why = report._dense_why(summary)
    assert len(why) == 2 and "15.3 cm" in why[0] and "(staying put: 5.4 cm)" in why[0]
    assert "34% of the recorded grasps" in why[0] and "1 grasp attempt in 15 rounds" in why[0]
    cond["met"] = True
    assert report._dense_why(summary) == []
    cond["met"] = False
    summary["single_step_first_seed"] = {}
    assert report._dense_why(summary) == []
