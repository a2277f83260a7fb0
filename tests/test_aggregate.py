"""The report's numbers: seeds aggregated, the goal check, labels, held-out gates."""

from __future__ import annotations

import numpy as np
import pytest
from report_fixtures import (
    CFG,
    CONFIG,
    _conditions,
    _methods,
    _same,
)

from grasp_mars.analysis import diagnostics
from grasp_mars.experiments import aggregate, figures, report_tables


def test_mean_std_is_over_seeds_with_ddof_one():
    r = aggregate.mean_std([0.2, 0.4, 0.6])
    assert r["mean"] == pytest.approx(0.4) and r["std"] == pytest.approx(0.2)
    assert aggregate.mean_std([0.7]) == {"mean": 0.7, "std": 0.0, "per_seed": [0.7]}


def test_goal_check_needs_the_level_and_the_lead(tmp_path):
    per_seed = [(0.95, 0.95, 0.72), (0.93, 0.93, 0.70), (0.97, 0.97, 0.74)]
    methods = _methods(
        tmp_path,
        {
            "mars_td3bc": per_seed,
            "mars_td3bc_packed": _same((0.90, 0.90, 0.70)),
            "multistep_td3bc": [(0.80, 0.80, 0.5), (0.82, 0.82, 0.5), (0.78, 0.78, 0.5)],
            "td3bc": _same((0.0, 0.0, 0.40)),
            "oracle": [(1.0, 1.0, 0.73)],
        },
    )
    assert methods["mars_td3bc"]["gsr"]["mean"] == pytest.approx(0.95)
    assert methods["mars_td3bc"]["gsr"]["std"] == pytest.approx(0.02)
    g = aggregate.goal_check(methods)
    c = _conditions(g)
    assert g["met"] and all(x["met"] is True for x in g["conditions"])
    assert c["lead_gsr"]["reference"] == "multistep_td3bc"
    assert c["lead_gsr"]["value"] == pytest.approx(0.15)
    assert c["lead_gsr"]["leads"] == {
        "multistep_td3bc": pytest.approx(0.15),
        "td3bc": pytest.approx(0.95),
    }
    # MSR: 0.72 against the oracle's 0.73 (>= 0.70), and 0.32 above vanilla TD3-BC's 0.40
    assert c["msr_oracle"]["target"] == pytest.approx(0.70) and c["msr_oracle"]["met"]
    assert c["lead_msr"]["reference"] == "td3bc"
    assert c["lead_msr"]["value"] == pytest.approx(0.32)
    # the oracle is a ceiling, not a method to lead
    assert all(x.get("reference") != "oracle" for k, x in c.items() if k.startswith("lead"))


def test_goal_table_packed_short_of_its_target(tmp_path):
    """Pile GSR 0.93, DR 0.91, but 0.80 on the packed layout: only that condition fails."""
    methods = _methods(
        tmp_path,
        {
            "mars_td3bc": _same((0.93, 0.91, 0.70)),
            "mars_td3bc_packed": _same((0.80, 0.80, 0.70)),
            "multistep_td3bc": _same((0.80, 0.78, 0.60)),
            "dense_td3bc": _same((0.10, 0.10, 0.55)),
            "oracle": [(0.95, 0.95, 0.72)],
        },
    )
    goal = aggregate.goal_check(methods)
    c = _conditions(goal)
    assert not goal["met"]
    assert [k for k, x in c.items() if not x["met"]] == ["packed_gsr"]
    assert c["packed_gsr"]["short_by"] == pytest.approx(0.05)
    assert c["pile_gsr"]["short_by"] == 0.0 and c["pile_dr"]["value"] == pytest.approx(0.91)
    text = report_tables.goal_table(goal)
    assert "| GSR on the pile | 0.930 | ≥ 0.90 | yes |" in text
    assert "| DR on the pile | 0.910 | ≥ 0.90 | yes |" in text
    assert "| GSR on the packed layout | 0.800 | ≥ 0.85 | no (short by 0.050) |" in text
    assert report_tables.verdict(goal) == (
        "Goal met: **no**: 1 of 7 conditions not met (GSR on the packed layout: short by 0.050)."
    )


def test_goal_msr_condition_is_one_sided_and_leads_the_single_step_baselines(tmp_path):
    rows = {
        "oracle": [(0.95, 0.95, 0.72)],
        "dense_td3bc": _same((0.0, 0.0, 0.60)),
        "frameskip_td3bc": _same((0.0, 0.0, 0.50)),
        # multistep is a sequence baseline: not in the single-step MSR condition
        "multistep_td3bc": _same((0.0, 0.0, 0.71)),
    }
    low = _conditions(
        aggregate.goal_check(_methods(tmp_path / "a", rows | {"mars_td3bc": _same((1, 1, 0.68))}))
    )
    assert not low["msr_oracle"]["met"] and low["msr_oracle"]["short_by"] == pytest.approx(0.01)
    assert low["lead_msr"]["reference"] == "dense_td3bc"
    assert low["lead_msr"]["value"] == pytest.approx(0.08)
    assert low["lead_msr"]["short_by"] == pytest.approx(0.02)
    text = report_tables.goal_table({"conditions": list(low.values())})
    assert "| MSR within 0.03 of the oracle's (0.720; MSR ≥ oracle − 0.03) | 0.680 | " in text
    assert "| ≥ 0.690 | no (short by 0.010) |" in text
    lead_row = "| MSR lead over the best single-step baseline, Dense-observation TD3-BC at 0.600 |"
    assert f"{lead_row} +0.080 | ≥ +0.10 | no (short by 0.020) |" in text
    # above the oracle's MSR is within the goal too
    high = _conditions(
        aggregate.goal_check(_methods(tmp_path / "b", rows | {"mars_td3bc": _same((1, 1, 0.80))}))
    )
    assert high["msr_oracle"]["met"] and high["lead_msr"]["met"]


def test_goal_lead_is_over_the_best_baseline_or_ablation_not_the_paper_row(tmp_path):
    methods = _methods(
        tmp_path,
        {
            "mars_td3bc": _same((0.93, 0.92, 0.70)),
            "mars_td3bc_plain_vae": _same((0.85, 0.70, 0.70)),
            "mars_td3bc_no_v": _same((0.60, 0.80, 0.70)),
            "td3bc": _same((0.0, 0.0, 0.40)),
            # the headline's own method without the changes: reported, not a rival
            "mars_td3bc_paper": _same((0.95, 0.95, 0.70)),
            "mars_td3bc_actor": _same((0.94, 0.94, 0.70)),
        },
    )
    goal = aggregate.goal_check(methods)
    c = _conditions(goal)
    assert goal["comparison_methods"] == ["td3bc", "mars_td3bc_no_v", "mars_td3bc_plain_vae"]
    assert c["lead_gsr"]["reference"] == "mars_td3bc_plain_vae"
    assert c["lead_gsr"]["value"] == pytest.approx(0.08) and not c["lead_gsr"]["met"]
    assert c["lead_dr"]["reference"] == "mars_td3bc_no_v"
    assert c["lead_dr"]["value"] == pytest.approx(0.12) and c["lead_dr"]["met"]
    text = report_tables.goal_table(goal)
    row = "| GSR lead over the best baseline or ablation, MARS-TD3-BC, plain c-VAE (ablation)"
    row += " at 0.850"
    assert f"{row} | +0.080 | ≥ +0.10 | no (short by 0.020) |" in text
    # no packed row, no oracle: not evaluated, and so the goal is not met
    assert c["packed_gsr"]["met"] is None and c["msr_oracle"]["met"] is None
    assert "| GSR on the packed layout | - | ≥ 0.85 | not evaluated |" in text
    verdict = report_tables.verdict(goal)
    assert verdict.startswith("Goal met: **no**: 1 of 7 conditions not met (GSR")
    assert "2 not evaluated (GSR on the packed layout; MSR within 0.03" in verdict


def test_goal_check_without_baselines_has_no_lead(tmp_path):
    methods = _methods(tmp_path, {"mars_td3bc": [(0.95, 0.95, 0.95)]})
    c = _conditions(aggregate.goal_check(methods))
    assert c["lead_gsr"]["reference"] is None and c["lead_gsr"]["met"] is None
    assert not aggregate.goal_check(methods)["met"]
    assert aggregate.goal_check({}) == {}


def test_labels_name_the_runs_settings(tmp_path):
    methods = _methods(
        tmp_path,
        {
            "mars_td3bc": _same((0.9, 0.9, 0.7), 1),
            "mars_td3bc_packed": _same((0.9, 0.9, 0.7), 1),
            "random_data": [(0.5, 0.5, 0.5)],
        },
    )
    k, r, m = CFG.candidates, CFG.refine_iters, CFG.map_proposals
    headline = (
        f"MARS-TD3-BC (grasp-map critic, gamma 0, {k} candidates + {m} map proposals + {r} "
        "refinement rounds, failure memory)"
    )
    assert methods["mars_td3bc"]["label"] == headline
    assert methods["mars_td3bc_packed"]["label"] == f"{headline} (packed)"
    assert methods["random_data"]["label"] == (
        "random mixed pick, 30% uniform, 1 cm jitter (recorded the data)"
    )
    assert aggregate.label("mars_td3bc_paper") == (
        "MARS-TD3-BC, paper-faithful (MLP critic, gamma 0.99, actor alone)"
    )
    assert aggregate.label("oracle_packed") == "oracle (privileged, ceiling) (packed)"


def test_gates_mark_each_value_against_its_target():
    diag = {
        "mars_td3bc": {
            "candidates_ranked": 64,
            "gates": {
                "critic_auc": 0.84,
                "critic_auc_near_object": 0.81,
                "near_object_interactions": 120,
                "policy_within_1_5cm": 0.95,
                "candidates_within_1_5cm": 0.40,
                "candidate_ranking_auc": float("nan"),
            },
        },
        "mars_td3bc_actor": {
            "candidates_ranked": 0,
            "gates": {
                "critic_auc": 0.86,
                "critic_auc_near_object": 0.79,
                "near_object_interactions": 120,
                "policy_within_1_5cm": 0.89,
            },
        },
        "multistep_td3bc": {"critic_auc": 0.5},  # older diagnostics: no gates, no crash
    }
    gates = aggregate.gate_checks(diag)
    assert gates["mars_td3bc"]["critic_auc"] == {"value": 0.84, "target": 0.85, "met": False}
    assert gates["mars_td3bc_actor"]["critic_auc"]["met"] is True
    assert gates["mars_td3bc"]["candidate_ranking_auc"]["met"] is None
    assert gates["multistep_td3bc"] == {}
    text = report_tables.gates_table(gates, {}, diag)
    cells = {
        ln.split("|")[1].strip(): [c.strip() for c in ln.strip("|").split("|")[1:]]
        for ln in text.splitlines()[2:]
    }
    assert cells[aggregate.label("mars_td3bc")] == [
        "0.840 (not met)",
        "0.810 (met; n = 120)",
        "0.950 (met)",
        "0.400 (not met)",
        "nan (n/a)",
        "64",
    ]
    assert cells["MARS-TD3-BC, actor alone"] == [
        "0.860 (met)",
        "0.790 (not met; n = 120)",
        "0.890 (not met)",
        "-",
        "-",
        "0",
    ]
    assert cells["Multistep TD3-BC"] == ["-"] * 5 + ["-"]
    assert "critic AUC (≥ 0.85)" in text.splitlines()[0]
    # the diagnostics table shows "-" for what a row lacks
    row = report_tables.diagnostics_table(diag, {}).splitlines()[-1]
    assert row.startswith("| Multistep TD3-BC | 0.500 / - | - (-) | - / - / - | - |")


def test_what_each_change_buys_lists_the_paper_the_actor_and_the_headline(tmp_path):
    methods = _methods(
        tmp_path,
        {
            "mars_td3bc": _same((0.93, 0.91, 0.70)),
            "mars_td3bc_actor": _same((0.60, 0.61, 0.66)),
            "mars_td3bc_paper": [(0.2, 0.25, 0.6), (0.3, 0.25, 0.6), (0.25, 0.25, 0.6)],
            "random_data": [(0.55, 0.5, 0.5)],
            "random": [(0.76, 0.7, 0.5)],
            "td3bc": _same((0.0, 0.0, 0.40)),
        },
    )
    text = report_tables.changes_table(methods, CONFIG)
    rows = [[c.strip() for c in ln.strip("|").split("|")] for ln in text.splitlines()[2:]]
    assert [r[0] for r in rows] == [
        methods[m]["label"]
        for m in ("mars_td3bc_paper", "mars_td3bc_actor", "mars_td3bc", "random_data", "random")
    ]
    assert rows[0][2:] == ["0.250 ± 0.050", "0.250 ± 0.000", "0.600 ± 0.000"]
    assert rows[1][2:] == ["0.600 ± 0.000", "0.610 ± 0.000", "0.660 ± 0.000"]
    assert rows[2][2:] == ["0.930 ± 0.000", "0.910 ± 0.000", "0.700 ± 0.000"]
    assert "MLP critic" in rows[0][1] and "gamma 0.99" in rows[0][1]
    assert "grasp-map critic, gamma 0 per interaction" in rows[1][1]
    assert f"{CFG.candidates} latents" in rows[2][1]
    assert f"{CFG.refine_iters} cross-entropy refinement rounds" in rows[2][1]
    assert "30% of the interactions pick uniformly" in rows[3][1] and "1 cm" in rows[3][1]


def test_auc_known_answers():
    assert diagnostics.auc(np.array([0.1, 0.2, 0.8, 0.9]), np.array([0, 0, 1, 1])) == 1.0
    assert diagnostics.auc(np.array([0.9, 0.8, 0.2, 0.1]), np.array([0, 0, 1, 1])) == 0.0
    assert diagnostics.auc(np.array([0.5, 0.5, 0.5, 0.5]), np.array([0, 1, 0, 1])) == 0.5
    # one of the two positives above both negatives, the other between them
    assert diagnostics.auc(np.array([0.1, 0.3, 0.2, 0.9]), np.array([0, 0, 1, 1])) == 0.75
    assert np.isnan(diagnostics.auc(np.array([0.1, 0.2]), np.array([1, 1])))


def test_mars_curve_keys_are_what_mars_logs():
    """mars_learning_curves.png asks for keys MARS's training log really has (forward's info,
    and val_ of it): a renamed loss term would silently drop a panel."""
    import torch

    from grasp_mars.policies.mars import MarsConfig, MarsPolicy

    cfg = MarsConfig(state_dim=12, hidden_dim=16, latent_dim=4)
    n = 3
    b = {
        "action": torch.zeros(n, cfg.horizon, cfg.action_dim),
        "action_mask": torch.ones(n, cfg.horizon, dtype=torch.bool),
        "cond_states": torch.zeros(n, cfg.n_encoder_states(), cfg.state_dim),
        "state": torch.zeros(n, cfg.state_dim),
        "next_state": torch.zeros(n, cfg.state_dim),
        "has_next": torch.ones(n, dtype=torch.bool),
    }
    _, info = MarsPolicy(cfg)(b, sample=False)
    logged = set(info) | {f"val_{k}" for k in info}
    assert set(figures.MARS_CURVE_KEYS) <= logged


def test_round_decisions_and_single_step_checks_read_each_row_once(tmp_path, monkeypatch):
    """round_decisions averages the rounds' decisions and sim seconds and sets the limit at
    30 s per object; single_step_checks diagnoses each single-step folder once, skips other
    rows, packed rows and later seeds, and files every interval row of a folder."""
    from grasp_mars.io import write_json

    rounds = [
        {"interactions": 12, "total_s": 4.0, "objects": 6, "attempts": 1},
        {"interactions": 18, "total_s": 6.0, "objects": 4, "attempts": 0},
    ]
    ev = tmp_path / "eval_td3bc"
    ev.mkdir()
    (tmp_path / "empty").mkdir()
    write_json(ev / "eval_info.json", {"per_round": rounds, "aggregated": {}})
    d = aggregate.round_decisions(ev)
    assert d == {
        "decisions_per_round": 15.0,
        "sim_s_per_round": 5.0,
        "time_limit_s_per_round": 150.0,
        "attempts": 1,
        "rounds": 2,
    }
    write_json(tmp_path / "empty" / "eval_info.json", {"per_round": []})
    with pytest.raises(ValueError, match="no rounds"):
        aggregate.round_decisions(tmp_path / "empty")

    calls = []

    def fake(policy_dir, encoded):
        calls.append(policy_dir)
        return {"close_at_grasp": 0.25}

    monkeypatch.setattr(diagnostics, "single_step_diagnostics", fake)
    evals = [
        {"method": "td3bc", "seed": 0, "dir": "p/td3bc", "eval": str(ev)},
        {"method": "td3bc@random16", "seed": 0, "dir": "p/td3bc", "eval": str(ev)},
        {"method": "td3bc", "seed": 1, "dir": "p/td3bc1", "eval": str(ev)},
        {"method": "dense_td3bc_packed", "seed": 0, "dir": "p/dense", "eval": str(ev)},
        {"method": "mars_td3bc", "seed": 0, "dir": "p/mars", "eval": str(ev)},
    ]
    out = aggregate.single_step_checks(evals, 0, "enc")
    assert set(out) == {"td3bc", "td3bc@random16"} and calls == ["p/td3bc"]
    assert out["td3bc@random16"] == {"close_at_grasp": 0.25, **d}


def test_the_lerobot_trained_row_is_paired_with_the_headlines_first_seed():
    """Row mars_td3bc_lerobot (one training seed) against the headline's first seed, per
    interval; met while every GSR difference lies within the band of two evaluations, and the
    report says so with the numbers."""
    from grasp_mars.experiments.report import _lerobot_train

    def row(gsr: list[float], dr: list[float]) -> dict:
        return {"gsr": aggregate.mean_std(gsr), "dr": aggregate.mean_std(dr), "rounds": 15}

    methods = {
        "mars_td3bc": row([0.955, 1.0, 0.966], [0.922, 1.0, 0.933]),
        "mars_td3bc@random16": row([0.957, 0.989, 0.989], [0.956, 0.978, 0.944]),
        "mars_td3bc_lerobot": row([0.978], [0.944]),
        "mars_td3bc_lerobot@random16": row([0.935], [0.944]),
    }
    check = aggregate.lerobot_train_check(methods)
    assert check["band"] == pytest.approx(0.049) and check["met"]
    by = {r["interval"]: r for r in check["rows"]}
    assert by["fixed16"]["gsr_diff"] == pytest.approx(0.023)  # against seed 0's 0.955, not 0.974
    assert by["random16"]["gsr_diff"] == pytest.approx(-0.022)
    text = "\n".join(_lerobot_train({"lerobot_train": check}))
    assert "0.955 / 0.922" in text and "0.978 / 0.944" in text and "+0.023 / +0.022" in text
    assert "within the noise band ±0.049" in text
    methods["mars_td3bc_lerobot@random16"] = row([0.90], [0.90])
    assert not aggregate.lerobot_train_check(methods)["met"]
    assert aggregate.lerobot_train_check({"mars_td3bc": methods["mars_td3bc"]}) == {}
    assert _lerobot_train({}) == []
