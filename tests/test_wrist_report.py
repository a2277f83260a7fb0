"""The report of the turning wrist: the unseen family's rows (NAME_unseen, NAME_unseen_packed),
their names and labels, and the wrist goal, one condition per split and interval."""

from __future__ import annotations

import pytest
from report_fixtures import _conditions, _methods, _same, _section, _summary

from grasp_mars.experiments import aggregate, report
from grasp_mars.experiments.methods import (
    base,
    packed_methods,
    pile_methods,
    split_of,
    split_row,
    unseen_methods,
)


def test_unseen_rows_are_named_split_and_labelled():
    assert split_row("oracle", "packed", "unseen") == "oracle_unseen_packed"
    assert split_row("oracle", "pile", "test") == "oracle"
    assert split_of("oracle_unseen_packed@random16") == ("packed", "unseen")
    assert split_of("mars_td3bc_unseen") == ("pile", "unseen")
    assert split_of("mars_td3bc_packed") == ("packed", "test")
    assert base("mars_td3bc_unseen_packed@random16") == "mars_td3bc"
    rows = {"oracle": 1, "oracle_unseen": 2, "oracle_packed": 3, "oracle_unseen_packed": 4}
    assert pile_methods(rows) == {"oracle": 1} and packed_methods(rows) == {"oracle_packed": 3}
    assert unseen_methods(rows) == {"oracle_unseen": 2, "oracle_unseen_packed": 4}
    assert aggregate.label("oracle_unseen_packed@random16") == (
        "oracle (privileged, ceiling), unseen family (packed), U{1..16}"
    )


def _wrist_rows(tmp_path) -> dict:
    rows = {}
    for interval in ("", "@random16"):
        rows |= {
            f"oracle{interval}": _same((0.97, 0.96, 0.70)),
            f"oracle_packed{interval}": _same((0.94, 0.93, 0.70)),  # short of 0.95
            f"oracle_unseen{interval}": _same((0.93, 0.90, 0.70)),
            f"oracle_unseen_packed{interval}": _same((1.0, 1.0, 0.70)),
            f"mars_td3bc{interval}": [(0.96, 0.95, 0.70), (0.94, 0.95, 0.70), (0.95, 0.95, 0.70)],
            f"mars_td3bc_packed{interval}": _same((0.93, 0.92, 0.70)),
            f"mars_td3bc_unseen{interval}": _same((0.86, 0.80, 0.70)),
            f"heightmap_oracle{interval}": [(0.90, 0.90, 0.70)],
            f"heightmap_oracle_packed{interval}": [(0.91, 0.91, 0.70)],
            f"heightmap_oracle_unseen{interval}": [(0.80, 0.80, 0.70)],
        }
    return _methods(tmp_path, rows)


def test_the_wrist_goal_has_one_condition_per_split_and_interval(tmp_path):
    methods = _wrist_rows(tmp_path)
    goal = aggregate.wrist_goal_check(methods)
    c = _conditions(goal)
    for interval in ("fixed16", "random16"):
        assert c[f"oracle_pile_test_{interval}"]["met"] is True
        assert c[f"oracle_packed_test_{interval}"]["met"] is False  # 0.94 < 0.95
        assert c[f"oracle_pile_unseen_{interval}"]["met"] is True  # 0.93 >= 0.90
        assert c[f"gsr_pile_test_{interval}"]["value"] == pytest.approx(0.95)
        assert c[f"dr_packed_test_{interval}"]["met"] is True  # 0.92 >= 0.92
        assert c[f"gsr_pile_unseen_{interval}"]["met"] is True  # 0.86 >= 0.85
        assert f"dr_pile_unseen_{interval}" not in c  # GSR alone on the unseen family
        # paired on the first scene set: 0.96 - 0.90; packed 0.93 - 0.91 is short of 0.03
        rule = c[f"rule_pile_test_{interval}"]
        assert rule["value"] == pytest.approx(0.06) and rule["met"] and rule["seeds"] == 1
        assert c[f"rule_packed_test_{interval}"]["met"] is False
        assert c[f"rule_pile_unseen_{interval}"]["value"] == pytest.approx(0.06)
        # the unseen packed split: the oracle only (no headline target), not evaluated for it
        assert c[f"oracle_packed_unseen_{interval}"]["met"] is True
        assert f"gsr_packed_unseen_{interval}" not in c
    assert goal["met"] is False
    del methods["heightmap_oracle_unseen"]
    c = _conditions(aggregate.wrist_goal_check(methods))
    assert c["rule_pile_unseen_fixed16"]["met"] is None  # not run: not evaluated
    assert aggregate.wrist_goal_check({}) == {}


def test_the_report_renders_the_unseen_family_and_the_wrist_goal(tmp_path):
    methods = _wrist_rows(tmp_path)
    summary = _summary(tmp_path / "s", [0.9, 0.9, 0.9], [0.2, 0.2, 0.2])
    keep = ("label", "seeds", "gsr", "dr", "msr", "mean_jerk_m_s3", "time_per_object_s", "rounds")
    summary["methods"] |= {m: {k: r[k] for k in keep} for m, r in methods.items()}
    summary["wrist_goal"] = aggregate.wrist_goal_check(methods)
    text = report.render(summary, analysis_md="")
    table = _section(text, "The unseen family")
    assert "unseen family (packed), U{1..16}" in table and "0.860 ± 0.000" in table
    goal = _section(text, "Goal check: the turning wrist")
    assert "GSR lead over the heightmap rule, test pile, protocol" in goal
    assert "+0.060" in goal and "≥ +0.03" in goal and "not met" in goal.lower()
