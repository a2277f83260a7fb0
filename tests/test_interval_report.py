"""The report under random and shorter intervals: NAME@INTERVAL rows, the intermittent goal,
the paper's ordering in words, the interval and latent-dimension studies and their figures."""

from __future__ import annotations

import pytest
from report_fixtures import CONFIG, _conditions, _methods, _same, _section, _summary

from grasp_mars.experiments import aggregate, report
from grasp_mars.experiments.figures import plot_interval_study, plot_latent_study
from grasp_mars.experiments.methods import at, base, interval_methods, interval_of, pile_methods


def _interval_rows(tmp_path) -> dict:
    rows = {
        "mars_td3bc": _same((0.90, 0.90, 0.70)),
        "mars_td3bc_packed": _same((0.87, 0.86, 0.70)),
        "mars_td3bc@random16": [(0.92, 0.95, 0.81), (0.88, 0.93, 0.81), (0.90, 0.92, 0.81)],
        "mars_td3bc_actor@random16": [(0.30, 0.32, 0.81)],
        "mars_td3bc_no_v@random16": [(0.89, 0.90, 0.81)],
        "mars_td3bc_no_dynamics@random16": [(0.70, 0.75, 0.81)],
        "multistep_td3bc@random16": [(0.20, 0.10, 0.60)],
        "td3bc@random16": [(0.14, 0.04, 0.79)],
        "dense_td3bc@random16": [(0.04, 0.01, 0.77)],
        "oracle": [(0.95, 0.95, 0.712)] * 3,
        "oracle@random16": [(0.98, 0.985, 0.81)] * 3,
        "oracle@fixed8": [(0.97, 0.95, 0.80)],
        "mars_td3bc@fixed8": [(0.86, 0.97, 0.80)],
        "oracle@random4": [(0.96, 0.93, 0.80)],
        "mars_td3bc_z2@random16": [(0.50, 0.55, 0.80)],
        "mars_td3bc_z16@random16": [(0.85, 0.90, 0.80)],
    }
    return _methods(tmp_path, rows)


def test_interval_rows_are_named_split_and_labelled():
    assert at("oracle", "fixed16") == "oracle" and at("oracle", "random16") == "oracle@random16"
    assert interval_of("oracle@fixed8") == "fixed8" and interval_of("oracle_packed") == "fixed16"
    assert base("mars_td3bc@random16") == "mars_td3bc" == base("mars_td3bc_packed")
    rows = {"oracle": 1, "oracle@random16": 2, "oracle_packed": 3, "td3bc@fixed8": 4}
    rows["mars_td3bc_z4@random16"] = 5  # a study's row, not the table's
    assert pile_methods(rows) == {"oracle": 1}
    assert interval_methods(rows, "random16") == {"oracle": 2}
    assert interval_methods(rows, "fixed16") == {"oracle": 1}
    head = aggregate.label("mars_td3bc", CONFIG)
    assert aggregate.label("mars_td3bc@random16", CONFIG) == f"{head}, U{{1..16}}"
    assert aggregate.label("oracle@fixed8").endswith(", every 8 waypoints")
    assert aggregate.label("mars_td3bc_z4@random16") == (
        "MARS-TD3-BC, latent dimension 4, U{1..16}"
    )


def test_the_intermittent_goal_has_one_condition_per_line_of_it(tmp_path):
    methods = _interval_rows(tmp_path)
    goal = aggregate.interval_goal_check(methods)
    c = _conditions(goal)
    assert c["oracle_random_dr"]["value"] == pytest.approx(0.985) and c["oracle_random_dr"]["met"]
    assert c["oracle_fixed8_dr"]["met"] is True
    assert c["random_gsr"]["value"] == pytest.approx(0.90) and c["random_gsr"]["met"]
    assert c["random_dr"]["value"] == pytest.approx(0.9333, abs=1e-4)
    assert c["fixed_gsr"]["met"] is True and c["fixed_packed_gsr"]["met"] is True
    assert c["fixed_msr"]["target"] == pytest.approx(0.682) and c["fixed_msr"]["met"]
    # dense below vanilla: the one condition not met, by how much
    assert c["dense_over_vanilla"]["value"] == pytest.approx(-0.10)
    assert c["dense_over_vanilla"]["met"] is False and goal["met"] is False
    tie = dict(methods)
    tie["dense_td3bc@random16"] = methods["td3bc@random16"]
    assert _conditions(aggregate.interval_goal_check(tie))["dense_over_vanilla"]["met"] is False
    # paired: the headline's first seed (0.92) against the one-seed ablation (0.70)
    assert goal["leads"]["mars_td3bc_no_dynamics"]["gsr"] == pytest.approx(0.22)
    assert goal["leads"]["mars_td3bc_no_dynamics"]["seeds"] == 1
    assert "frameskip_td3bc" not in goal["leads"]  # not run: not compared
    assert aggregate.interval_goal_check(pile_methods(methods)) == {}  # no U{1..16} row


def test_the_studies_take_the_first_seeds_points(tmp_path):
    import json

    methods = _interval_rows(tmp_path)
    st = aggregate.studies(methods)
    assert list(st["interval"]["oracle"]) == ["fixed8", "fixed16", "random4", "random16"]
    assert st["interval"]["mars_td3bc"]["random16"]["gsr"] == pytest.approx(0.92)  # seed 0
    assert "multistep_td3bc" not in st["interval"]  # one interval: no study
    assert list(st["latent_dim"]) == ["2", "8", "16"]
    assert st["latent_dim"]["8"]["gsr"] == pytest.approx(0.92)  # the headline's row
    assert st["latent_interval"] == "random16"
    # a point over the first rounds of a table's row: the same scenes as a study's point
    info = {"per_round": [
        {"attempts": 2, "successes": 2, "removed": 2, "objects": 2, "msr": 0.8, "total_s": 9.0},
        {"attempts": 4, "successes": 1, "removed": 0, "objects": 2, "msr": 0.6, "total_s": 9.0},
    ]}  # fmt: skip
    folder = tmp_path / "two_rounds"
    folder.mkdir()
    (folder / "eval_info.json").write_text(json.dumps(info))
    methods["mars_td3bc@random16"]["eval_dirs"] = [str(folder)]
    st = aggregate.studies(methods, rounds=1)
    assert st["latent_dim"]["8"] == {"gsr": 1.0, "dr": 1.0, "msr": 0.8, "rounds": 1}
    both = aggregate.studies(methods, rounds=None)["latent_dim"]["8"]
    assert both["gsr"] == pytest.approx(0.5) and both["dr"] == pytest.approx(0.5)


def test_the_report_renders_the_interval_tables_goal_ordering_and_studies(tmp_path):
    methods = _interval_rows(tmp_path)
    summary = _summary(tmp_path / "s", [0.9, 0.9, 0.9], [0.2, 0.2, 0.2])
    keep = ("label", "seeds", "gsr", "dr", "msr", "mean_jerk_m_s3", "time_per_object_s", "rounds")
    summary["methods"] |= {m: {k: r[k] for k in keep} for m, r in methods.items() if "@" in m}
    summary["interval_goal"] = aggregate.interval_goal_check(methods)
    summary["studies"] = aggregate.studies(methods)
    text = report.render(summary, analysis_md="")
    table = _section(text, "Results under intervals U{1..16}")
    assert "U{1..16}" in table and "0.900 ± 0.020" in table
    assert "every 8 waypoints" not in table and "latent" not in table  # not the studies' rows
    goal = _section(text, "Goal check: intermittent control")
    assert "Goal met: **no**" in goal and "dense-observation TD3-BC" in goal
    assert "| > 0 | no (-0.100) |" in goal
    assert "The scale condition v: no measurable effect" in goal
    assert "The dynamics head: helps (GSR lead +0.220, beyond ±0.099 on 1 scene set)" in goal
    assert "The critic's selection among candidates: helps" in goal
    study = _section(text, "Interval study")
    assert "0.97 / 0.95" in study and "figures/interval_study.png" in study
    latent = _section(text, "Latent-dimension study")
    assert "| 2 | 0.500 |" in latent
    # a summary of an older run has none of these sections
    old = _summary(tmp_path / "o", [0.9, 0.9, 0.9], [0.2, 0.2, 0.2])
    text = report.render(old, analysis_md="")
    assert "Interval study" not in text and "intermittent control" not in text


def test_the_sensitivity_figures_are_drawn(tmp_path):
    st = aggregate.studies(_interval_rows(tmp_path / "rows"))
    plot_interval_study(st["interval"], tmp_path / "i.png")
    plot_latent_study(st["latent_dim"], tmp_path / "l.png", "U{1..16}")
    for f in ("i.png", "l.png"):
        assert (tmp_path / f).stat().st_size > 10_000


def test_the_fixed_goals_leads_are_paired_with_a_one_seed_row(tmp_path):
    """A comparison row of one training seed met the headline's first scene set only: the lead
    is the headline's first seed against it, not its mean over all three."""
    rows = {
        "mars_td3bc": [(0.9, 0.9, 0.7), (0.6, 0.6, 0.7), (0.6, 0.6, 0.7)],
        "multistep_td3bc": [(0.5, 0.5, 0.5)],
    }
    goal = aggregate.goal_check(_methods(tmp_path, rows))
    lead = _conditions(goal)["lead_gsr"]
    assert lead["value"] == pytest.approx(0.4) and lead["leads"]["multistep_td3bc"] == (
        pytest.approx(0.4)
    )
