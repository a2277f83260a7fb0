"""The reproduction report: its arithmetic, its markdown on a small fixture, and the
reproduce command's refusals."""

import json
from dataclasses import asdict
from pathlib import Path

import draccus
import numpy as np
import pytest

from grasp_mars.analysis import diagnostics
from grasp_mars.analysis.encoder_probe import ProbeEncoderConfig
from grasp_mars.analysis.mars_analysis import AnalyzeMarsConfig, PolicyPath
from grasp_mars.apps.evaluate import EvalConfig
from grasp_mars.apps.generate import GenerateConfig
from grasp_mars.cli import reproduce as reproduce_cli
from grasp_mars.data.loading import DatasetSpec
from grasp_mars.experiments import aggregate, figures, report
from grasp_mars.experiments.reproduce import ReproduceConfig
from grasp_mars.experiments.stages import Runs, policy_config
from grasp_mars.io import config_to_dict, write_json
from grasp_mars.perception.encoded import EncoderPath
from grasp_mars.policies.factory import PolicySpec
from grasp_mars.training.encoder import TrainEncoderConfig
from grasp_mars.training.train import TrainConfig


def _eval(tmp_path, name: str, gsr: float, dr: float, msr: float):
    d = tmp_path / name
    d.mkdir(parents=True)
    agg = {
        "gsr": gsr,
        "dr": dr,
        "msr": msr,
        "rounds": 15,
        "mean_jerk_m_s3": 30.0,
        "time_per_object_s": 7.0,
        "eval_s": 60.0,
    }
    (d / "eval_info.json").write_text(json.dumps({"aggregated": agg, "per_round": []}))
    return str(d)


def test_mean_std_is_over_seeds_with_ddof_one():
    r = aggregate.mean_std([0.2, 0.4, 0.6])
    assert r["mean"] == pytest.approx(0.4) and r["std"] == pytest.approx(0.2)
    assert aggregate.mean_std([0.7]) == {"mean": 0.7, "std": 0.0, "per_seed": [0.7]}


CFG = ReproduceConfig(seeds=[0, 1, 2], dataset_rounds=12, alpha=10.0)
CONFIG = asdict(CFG)  # as the report records it
SCRIPTED = ("oracle", "random", "random_data")


def _methods(tmp_path, rows: dict[str, list[tuple[float, float, float]]]) -> dict:
    """Aggregated methods of made-up evaluations: per method, one (GSR, DR, MSR) per training
    seed (the scripted policies, and their _packed rows, one with seed None)."""
    evals = []
    for method, per_seed in rows.items():
        scripted = method.removesuffix(aggregate.PACKED) in SCRIPTED
        for s, (g, d, m) in enumerate(per_seed):
            folder = _eval(tmp_path, f"{method}_{s}", g, d, m)
            seed, policy = (None, None) if scripted else (s, f"p_{method}_{s}")
            evals.append({"method": method, "seed": seed, "dir": policy, "eval": folder})
    return aggregate.aggregate_methods(evals, CONFIG)


def _same(v: tuple[float, float, float], n: int = 3) -> list[tuple[float, float, float]]:
    return [v] * n


def _conditions(goal: dict) -> dict[str, dict]:
    return {c["key"]: c for c in goal["conditions"]}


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
    text = report._goal_table(goal)
    assert "| GSR on the pile | 0.930 | ≥ 0.90 | yes |" in text
    assert "| DR on the pile | 0.910 | ≥ 0.90 | yes |" in text
    assert "| GSR on the packed layout | 0.800 | ≥ 0.85 | no (short by 0.050) |" in text
    assert report._verdict(goal) == (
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
    text = report._goal_table({"conditions": list(low.values())})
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
    text = report._goal_table(goal)
    row = "| GSR lead over the best baseline or ablation, MARS-TD3-BC, plain c-VAE (ablation)"
    row += " at 0.850"
    assert f"{row} | +0.080 | ≥ +0.10 | no (short by 0.020) |" in text
    # no packed row, no oracle: not evaluated, and so the goal is not met
    assert c["packed_gsr"]["met"] is None and c["msr_oracle"]["met"] is None
    assert "| GSR on the packed layout | - | ≥ 0.85 | not evaluated |" in text
    assert report._verdict(goal).startswith("Goal met: **no**: 1 of 7 conditions not met (GSR")
    assert "2 not evaluated (GSR on the packed layout; MSR within 0.03" in report._verdict(goal)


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
    k, r = CFG.candidates, CFG.refine_iters
    headline = f"MARS-TD3-BC (grasp-map critic, gamma 0, {k} candidates + {r} refinement rounds)"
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
    text = report._gates_table(gates, {}, diag)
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
    row = report._diagnostics_table(diag, {}).splitlines()[-1]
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
    text = report._changes_table(methods, CONFIG)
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


def test_reproduce_never_overwrites_a_report(tmp_path, capsys):
    res = tmp_path / "results"
    res.mkdir()
    (res / "REPORT.md").write_text("mine")
    out = tmp_path / "work"
    code = reproduce_cli.main([f"--results_dir={res}", f"--output_dir={out}"])
    err = capsys.readouterr().err.strip()
    assert code == 2 and len(err.splitlines()) == 1 and "overwrite_results" in err
    assert (res / "REPORT.md").read_text() == "mine" and not out.exists()


@pytest.mark.parametrize(
    "flag",
    ["--variants=[mars,bogus]", "--baselines=[nope]", "--seeds=[0,0]", "--mars_encoder_states=all"],
)
def test_reproduce_refuses_bad_flags_before_any_work(tmp_path, capsys, flag):
    out = tmp_path / "work"
    code = reproduce_cli.main([flag, f"--results_dir={tmp_path / 'r'}", f"--output_dir={out}"])
    assert code == 2 and len(capsys.readouterr().err.strip().splitlines()) == 1
    assert not out.exists()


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


# ---- render: summary.json -> REPORT.md, on a small fixture ------------------------------------
DIAG = {
    "held_out_interactions": 42,
    "critic_auc": 0.612,
    "critic_advantage_auc": 0.534,
    "grasp_point_error_cm": 4.81,
    "grasp_point_error_constant_cm": 4.93,
    "nearest_object_xy_cm": {"policy": 4.8, "recorded": 1.7, "constant": 4.9, "prior_samples": 3.3},
    "actor_saturated": 0.125,
    "bc_target_clipped": 0.031,
    "decoder_state_sensitivity_cm": 0.4,
    "gates": {
        "critic_auc": 0.612,
        "critic_auc_near_object": 0.55,
        "near_object_interactions": 30,
        "policy_within_1_5cm": 0.92,
        "candidates_within_1_5cm": 0.35,
        "candidate_ranking_auc": 0.86,
    },
    "candidates_ranked": 64,
}
SKIPPED = "auc: 3 of 10 scores are NaN or infinite"


def _section(text: str, title: str) -> str:
    """The text of REPORT.md's section ``## title...`` (up to the next section)."""
    start = text.index(f"\n## {title}")
    end = text.find("\n## ", start + 1)
    return text[start : end if end > 0 else None]


def _row(text: str, first_cell: str, section: str = "Results") -> list[str]:
    """The cells of the table row whose first cell is ``first_cell``, in ``section``."""
    lines = _section(text, section).splitlines()
    rows = [ln for ln in lines if ln.startswith(f"| {first_cell} |")]
    assert len(rows) == 1, (first_cell, rows)
    return [c.strip() for c in rows[0].strip("|").split("|")]


HEADLINE = aggregate.label("mars_td3bc", CONFIG)
MULTISTEP = aggregate.label("multistep_td3bc", CONFIG)


def _summary(tmp_path, mars: list[float], baseline: list[float]) -> dict:
    """A summary.json of a made-up run: the headline and multistep TD3-BC at the given GSR
    (= DR = MSR) per seed, the headline's actor alone and the paper row below them, the oracle,
    the random policies, and the packed layout's rows."""
    rows = {
        "mars_td3bc": [(v, v, v) for v in mars],
        "mars_td3bc_actor": _same((0.40, 0.40, 0.60)),
        "mars_td3bc_paper": _same((0.24, 0.25, 0.65)),
        "multistep_td3bc": [(v, v, v) for v in baseline],
        "oracle": [(1.0, 1.0, 0.70)],
        "random_data": [(0.55, 0.55, 0.50)],
        "random": [(0.76, 0.76, 0.50)],
        "mars_td3bc_packed": [(v - 0.1, v - 0.1, v) for v in mars],
        "oracle_packed": [(0.97, 0.97, 0.70)],
    }
    methods = _methods(tmp_path, rows)
    keep = ("label", "seeds", "gsr", "dr", "msr", "mean_jerk_m_s3", "time_per_object_s", "rounds")
    return {
        "methods": {m: {k: r[k] for k in keep} for m, r in methods.items()},
        "goal": aggregate.goal_check(methods),
        "ablation": {
            "mars": {
                "recon_error_cm": aggregate.mean_std([1.25, 1.35]),
                "latent_delta_spearman": aggregate.mean_std([0.2, 0.1]),
            }
        },
        "dataset": {
            "rounds": 12,
            "frames": 1234,
            "attempts": 72,
            "successes": 50,
            "gsr": 0.694,
            "mb": 3.0,
            "generate_wall_s": 120.0,
        },
        "encoder_probe": {},
        "diagnostics_first_seed": {"mars_td3bc": DIAG},
        "diagnostics_skipped": {"multistep_td3bc": SKIPPED},
        "pretrained_mb": {"skipped": "25.0 MB > 20.0 MB"},
        "replays": {},
        "config": CONFIG,
        "commands": {
            "reproduce": "grasp-mars-reproduce --dataset_rounds=12 --alpha=10.0",
            "stages": [
                {"seed": None, "stage": "dataset", "command": "grasp-mars-generate --rounds=12"},
                {"seed": 0, "stage": "mars_td3bc", "command": "grasp-mars-train --seed=0"},
                {"seed": 1, "stage": "mars_td3bc", "command": "grasp-mars-train --seed=1"},
                {"seed": 2, "stage": "mars_td3bc", "command": "grasp-mars-train --seed=2"},
            ],
        },
        "wall_s": {"dataset": 60.0, "evaluate": 90.0},
        "hardware": {
            "cpu": "a CPU",
            "cpu_count": 2,
            "memory_gb": 8.0,
            "gpu": "none",
            "platform": "x",
        },
        "versions": {"torch": "2.10.0"},
    }


def test_render_puts_each_number_in_its_row(tmp_path):
    summary = _summary(tmp_path, [0.95, 0.93, 0.97], [0.80, 0.82, 0.78])
    text = report.render(summary, probe_md="| probe |\n|---|\n", analysis_md="We found X.\n")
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


# ---- write_report on tiny fake stage folders with real records --------------------------------
def _train_record(cfg) -> dict:
    """What grasp_mars.training.loop.run writes to train_config.json."""
    return json.loads(json.dumps(draccus.encode(cfg), default=str))


def _log(folder: Path, keys: tuple[str, ...]) -> None:
    rows = [{"step": s, **{k: 1.0 / s for k in keys}} for s in (10, 20, 30)]
    (folder / "train_log.jsonl").write_text("".join(json.dumps(r) + "\n" for r in rows))


def _fake_run(root: Path) -> tuple[ReproduceConfig, Runs]:
    """The folders of a 2-seed run (MARS, MARS-TD3-BC with its actor-alone and packed rows,
    multistep TD3-BC, the oracle and the random policies on both layouts), each with the
    record its command writes, and made-up results."""
    cfg = ReproduceConfig(
        output_dir=str(root),
        results_dir=str(root / "results"),
        dataset_rounds=12,
        seeds=[0, 1],
        variants=["mars"],
        baselines=["multistep_td3bc"],
        candidates=8,
        refine_iters=2,
        rounds=2,
        mars_steps=30,
        td3bc_steps=40,
        alpha=10.0,
    )
    data, enc, encoded, probe = (root / n for n in ("dataset_d", "encoder_e", "encoded_x", "pr"))
    for d in (data, enc, encoded / "meta", probe):
        d.mkdir(parents=True)
    gen = GenerateConfig(output_dir=str(data), rounds=12, workers=2)
    gen.policy.random.pick = "depth"
    write_json(data / "generate_config.json", {"config": config_to_dict(gen)})
    stats = {"rounds": 12, "frames": 1152, "attempts": 72, "successes": 50, "gsr": 50 / 72}
    stats |= {"bytes": 3e6, "wall_s_this_run": 40.0}
    write_json(data / "generate_stats.json", {"stats": stats})
    tenc = TrainEncoderConfig(dataset=DatasetSpec(root=str(data)), output_dir=str(enc), steps=25)
    write_json(enc / "train_config.json", _train_record(tenc))
    (enc / "model.safetensors").write_bytes(b"0" * 100)
    meta = {"encoder": {"path": str(enc)}, "source_dataset": str(data)}
    write_json(encoded / "meta" / "grasp_mars_encoder.json", meta)
    pcfg = ProbeEncoderConfig(
        dataset=DatasetSpec(root=str(data)),
        encoder=EncoderPath(path=str(enc)),
        output_dir=str(probe),
        frames="all",
        test_fraction=0.25,
    )
    probe_rec = {"trained_xy_error_m": 0.02, "random_xy_error_m": 0.05, "config": asdict(pcfg)}
    write_json(probe / "probe.json", probe_rec)
    (probe / "probe_table.md").write_text("| probe | xy error |\n|---|---|\n| trained | 2 cm |\n")
    runs = Runs(data, enc, encoded, probe)

    def evaluate(
        method: str, seed, spec: PolicySpec, gsr: float, layout: str = "pile", tag: str = ""
    ) -> None:
        out = root / f"eval_{method}_{seed}{tag}"
        out.mkdir()
        ecfg = EvalConfig(policy=spec, rounds=2, output_dir=str(out))
        ecfg.scene.layout = layout
        agg = {"gsr": gsr, "dr": gsr, "msr": 0.6, "rounds": 2, "eval_s": 10.0}
        info = {"aggregated": agg, "per_round": [], "config": config_to_dict(ecfg)}
        write_json(out / "eval_info.json", info | {"versions": {"torch": "2.10.0"}})
        runs.evals.append({"method": method, "seed": seed, "dir": spec.path, "eval": str(out)})

    mixed = PolicySpec(type="random")
    mixed.random.pick, mixed.random.pick_jitter_m = cfg.pick, cfg.pick_jitter_m
    for layout, suffix in (("pile", ""), ("packed", "_packed")):
        evaluate(f"oracle{suffix}", None, PolicySpec(type="oracle"), 0.93, layout)
        evaluate(f"random{suffix}", None, PolicySpec(type="random"), 0.76, layout)
        evaluate(f"random_data{suffix}", None, mixed, 0.55, layout)
    for seed, (g_mars, g_multi) in enumerate([(0.30, 0.0), (0.20, 0.1)]):
        m, a = root / f"mars_mars_{seed}", root / f"analysis_mars_{seed}"
        m.mkdir()
        a.mkdir()
        tm = TrainConfig(
            dataset=DatasetSpec(root=str(encoded)),
            policy=policy_config("mars"),
            steps=30,
            seed=seed,
            output_dir=str(m),
        )
        write_json(m / "train_config.json", _train_record(tm))
        _log(m, ("loss", "recon", "kl", "dyn", "val_recon"))
        acfg = AnalyzeMarsConfig(
            policy=PolicyPath(path=str(m)),
            dataset=DatasetSpec(root=str(encoded)),
            output_dir=str(a),
        )
        analysis = {"recon_error_cm": 1.2 + 0.2 * seed, "latent_delta_spearman": 0.15}
        write_json(a / "mars_analysis.json", analysis | {"config": asdict(acfg)})
        (a / "tsne.png").write_bytes(b"not really a png")
        runs.mars_runs.append({"variant": "mars", "seed": seed, "dir": str(m), "analysis": str(a)})
        for kind, gsr in (("mars_td3bc", g_mars), ("multistep_td3bc", g_multi)):
            p = root / f"{kind}_{seed}"
            p.mkdir()
            extra = {"mars_path": str(m)} if kind == "mars_td3bc" else {}
            tp = TrainConfig(
                dataset=DatasetSpec(root=str(encoded)),
                policy=policy_config(kind, alpha=10.0, **extra),
                steps=40,
                seed=seed,
                output_dir=str(p),
            )
            write_json(p / "train_config.json", _train_record(tp))
            _log(p, ("q_mean", "critic_loss", "bc_loss"))
            if kind != "mars_td3bc":
                evaluate(kind, seed, PolicySpec(path=str(p)), gsr)
                continue
            (p / "mars").mkdir()
            (p / "mars" / "model.safetensors").write_bytes(b"1" * 100)
            write_json(p / "config.json", {"type": "mars_td3bc", "candidates": 0})
            select = PolicySpec(path=str(p), candidates=8, refine_iters=2)
            evaluate(kind, seed, select, gsr)
            actor = PolicySpec(path=str(p), candidates=0, refine_iters=0)
            evaluate("mars_td3bc_actor", seed, actor, gsr / 2)
            evaluate("mars_td3bc_packed", seed, select, gsr - 0.1, "packed")
            summary = {"steps": 40, "config": {"batch_size": 128}, "transition": "interaction"}
            summary |= {"transitions_train": 60, "final": {"wall_s": 90.0 + 30 * seed}}
            summary["config"]["policy"] = {"mars_path": str(m)}
            write_json(p / "train_summary.json", summary)
            write_json(m / "train_summary.json", {"steps": 30, "final": {"wall_s": 12.0}})
    # lerobot's ACT on the successes: one training seed, evaluated on both seeds' scenes
    from grasp_mars.apps.export_lerobot import ExportConfig
    from grasp_mars.experiments import lerobot_stages

    export = root / "lerobot_successes_x"
    export.mkdir()
    ecfg = ExportConfig(dataset=DatasetSpec(root=str(data)), output_dir=str(export))
    ecfg.episodes = "successes"
    stats = {"episodes": 50, "frames": 800, "selection": "successes"}
    write_json(export / "grasp_mars_export.json", {"config": asdict(ecfg), "stats": stats})
    runs.exports.append(str(export))
    act = root / "act_successes_y"
    args = lerobot_stages.train_command(export, "act", act, 20, 8, 0)
    (act / lerobot_stages.PRETRAINED).mkdir(parents=True)
    record = {"command": "lerobot-train " + " ".join(args), "episodes": "successes"}
    record |= {"dataset_episodes": 50, "steps": 20, "batch_size": 8, "epochs": 0.2}
    record |= {"parameters": 15_545_347, "wall_s": 300.0}
    write_json(act / lerobot_stages.RECORD, record)
    folder = str(act / lerobot_stages.PRETRAINED)
    for j, gsr in enumerate((0.26, 0.18)):  # a better reference than multistep TD3-BC's 0.05
        evaluate("act_successes", 0, PolicySpec(path=folder), gsr, tag=f"_scenes{j}")
    return cfg, runs


def test_write_report_quotes_each_stages_recorded_config(tmp_path, monkeypatch, capsys):
    calls = []

    def fake_diagnostics(policy_dir, encoded, candidates=None):
        calls.append((Path(policy_dir).name, candidates))
        if "multistep" in str(policy_dir):
            raise ValueError(SKIPPED)
        return DIAG

    monkeypatch.setattr(diagnostics, "policy_diagnostics", fake_diagnostics)
    cfg, runs = _fake_run(tmp_path / "work")
    results = Path(cfg.results_dir)
    summary = report.write_report(cfg, results, runs, {"dataset": 30.0})
    text = (results / "REPORT.md").read_text()
    # REPORT.md is summary.json rendered: re-rendering the written file gives the same text
    saved = json.loads((results / "summary.json").read_text())
    assert report.render(saved, (runs.probe_dir / "probe_table.md").read_text()) == text

    stages = {(r["seed"], r["stage"]): r["command"] for r in summary["commands"]["stages"]}
    assert list(stages)[:11] == [
        (None, "dataset"),
        (None, "encoder"),
        (None, "encoded dataset"),
        (None, "encoder probe"),
        (None, "export for lerobot"),
        *((None, f"eval {m}{s}") for s in ("", "_packed") for m in SCRIPTED),
    ]
    root = tmp_path / "work"
    for seed in (0, 1):
        mt = stages[(seed, "mars_td3bc")].split()
        assert mt[:2] == ["grasp-mars-train", "--policy.type=mars_td3bc"]
        assert {"--steps=40", "--policy.alpha=10.0"} <= set(mt)
        assert f"--policy.mars_path={root}/mars_mars_{seed}" in mt
        # seed 0, the batch size, tau: defaults, not quoted
        defaults = ("--batch_size", "--resume", "--policy.tau", "--seed=0")
        assert not any(t.startswith(defaults) for t in mt)
        assert ("--seed=1" in mt) == (seed == 1)
        assert ("--seed=1" in stages[(seed, "MARS mars")].split()) == (seed == 1)
        assert (
            f"--policy.path={root}/multistep_td3bc_{seed}" in stages[(seed, "eval multistep_td3bc")]
        )
        # the actor-alone and packed rows evaluate the headline's folder: no second training
        assert (seed, "mars_td3bc_actor") not in stages
        assert "--policy.candidates=0" in stages[(seed, "eval mars_td3bc_actor")].split()
        packed = stages[(seed, "eval mars_td3bc_packed")].split()
        assert {"--policy.candidates=8", "--policy.refine_iters=2", "--scene.layout=packed"} <= (
            set(packed)
        )
    assert stages[(None, "dataset")] == (
        f"grasp-mars-generate --workers=2 --output_dir={root}/dataset_d --rounds=12 "
        "--policy.random.pick=depth"
    )
    assert stages[(None, "eval random")] == (
        f"grasp-mars-eval --policy.type=random --rounds=2 --output_dir={root}/eval_random_None"
    )
    assert summary["commands"]["reproduce"] == (
        f"grasp-mars-reproduce --output_dir={root} --results_dir={root}/results "
        "--dataset_rounds=12 --mars_steps=30 --td3bc_steps=40 --alpha=10.0 --seeds=[0,1] "
        "--variants=[mars] --baselines=[multistep_td3bc] --candidates=8 --refine_iters=2 "
        "--rounds=2"
    )
    commands = text[text.index("## Commands") :]
    details = commands.index("<details><summary>training seed 1 (")
    assert (
        commands.index(stages[(0, "mars_td3bc")])
        < details
        < commands.index(stages[(1, "mars_td3bc")])
    )

    # numbers: the pile and the packed layout in their own tables
    headline = "MARS-TD3-BC (grasp-map critic, gamma 0, 8 candidates + 2 refinement rounds)"
    assert _row(text, headline)[1:4] == ["2", "2", "0.250 ± 0.071"]
    assert _row(text, "MARS-TD3-BC (grasp-map critic, gamma 0), actor alone")[3] == (
        "0.125 ± 0.035"
    )
    assert _row(text, f"{headline} (packed)", "Packed layout")[3] == "0.150 ± 0.071"
    assert _row(text, "GSR on the packed layout", "Goal")[1:] == [
        "0.150",
        "≥ 0.85",
        "no (short by 0.700)",
    ]
    assert summary["goal"]["met"] is False and summary["goal"]["method"] == "mars_td3bc"
    assert saved["methods"]["mars_td3bc_packed"]["gsr"]["mean"] == pytest.approx(0.15)
    # diagnostics: the first seed's sequence policies, each with the candidates it acts with
    assert calls == [("mars_td3bc_0", 8), ("mars_td3bc_0", 0), ("multistep_td3bc_0", 0)]
    assert set(summary["diagnostics_first_seed"]) == {"mars_td3bc", "mars_td3bc_actor"}
    assert summary["diagnostics_first_seed"]["mars_td3bc_actor"]["candidates_ranked"] == 0
    assert summary["gates_first_seed"]["mars_td3bc"]["critic_auc"]["met"] is False
    assert summary["diagnostics_skipped"] == {"multistep_td3bc": SKIPPED}
    multistep = "Multistep TD3-BC (grasp-map critic, gamma 0)"
    assert f"Not diagnosed: {multistep} ({SKIPPED})" in text
    assert "diagnostics of multistep_td3bc skipped" in capsys.readouterr().out
    # figures and the pretrained copy, which acts as the headline on its own
    figures_ = ("comparison", "comparison_packed", "learning_curves", "mars_learning_curves")
    for f in (*figures_, "tsne_mars"):
        assert (results / "figures" / f"{f}.png").is_file(), f
    pre = results / "pretrained" / "mars_td3bc"
    assert (pre / "mars" / "model.safetensors").is_file()
    pre_config = json.loads((pre / "config.json").read_text())
    assert (pre_config["candidates"], pre_config["refine_iters"]) == (8, 2)
    assert set(summary["pretrained_mb"]) == {"encoder", "mars", "mars_td3bc"}
    assert "candidates 8, refine_iters 2" in _section(text, "Pretrained models")


def test_the_lerobot_rows_are_led_costed_and_quoted(tmp_path, monkeypatch):
    """ACT (one training seed on every seed's scenes) is a row of one seed, a reference the
    headline must lead, and a line of the training cost; its export and lerobot-train command
    are quoted from their records."""
    monkeypatch.setattr(diagnostics, "policy_diagnostics", lambda *a, **k: DIAG)
    cfg, runs = _fake_run(tmp_path / "work")
    summary = report.write_report(cfg, Path(cfg.results_dir), runs, {"lerobot_train": 300.0})
    text = (Path(cfg.results_dir) / "REPORT.md").read_text()
    act = "ACT (lerobot, successes only)"
    assert _row(text, act)[1:4] == ["1", "2", "0.220 ± 0.057"]
    lead = next(c for c in summary["goal"]["conditions"] if c["key"] == "lead_gsr")
    assert lead["reference"] == "act_successes"
    assert lead["value"] == pytest.approx(0.25 - 0.22)
    assert lead["leads"]["multistep_td3bc"] == pytest.approx(0.25 - 0.05)
    assert (
        "Against lerobot's own policies the headline does **not** lead every one by ≥ 0.10: "
        "ACT (lerobot, successes only) GSR +0.030, DR +0.030." in _section(text, "Goal check")
    )
    cost = _row(text, act, "Training cost")
    assert cost[1:] == ["lerobot-train", "50 interactions (successes)", "20 × 8", "0.2",
                        "15.5 M", "5.0", "-"]  # fmt: skip
    headline = _row(text, HEADLINE_8_2, "Training cost")
    assert headline[1:4] == ["grasp-mars-train", "60 interaction transitions", "40 × 128"]
    assert headline[6:] == ["1.8 ± 0.4", "0.2 ± 0.0"]  # 90 s and 120 s; MARS 12 s a seed
    stages = {(r["seed"], r["stage"]): r["command"] for r in summary["commands"]["stages"]}
    root = tmp_path / "work"
    assert stages[(None, "export for lerobot")] == (
        f"grasp-mars-export-lerobot --dataset.root={root}/dataset_d "
        f"--output_dir={root}/lerobot_successes_x --episodes=successes"
    )
    train = stages[(0, "act_successes")].split()
    assert train[:2] == ["lerobot-train", "--dataset.repo_id=grasp_mars/lerobot_successes_x"]
    assert {"--policy.type=act", "--steps=20", "--policy.chunk_size=16"} <= set(train)
    assert "lerobot-train (ACT, Diffusion Policy)" in _section(text, "Hardware")
    assert "training seed 0, evaluated on every evaluation seed" in _section(text, "Setup")
    assert "and the lerobot rows (one training seed): mean ± std over the evaluation seeds" in (
        _section(text, "Results")
    )


HEADLINE_8_2 = "MARS-TD3-BC (grasp-map critic, gamma 0, 8 candidates + 2 refinement rounds)"


def test_per_seed_scenes_pair_each_training_seed_with_its_own_evaluation_seed(tmp_path):
    from grasp_mars.experiments.reproduce import eval_seeds

    cfg = ReproduceConfig(seeds=[4, 7, 9], eval_seed=10)
    assert eval_seeds(cfg) == {4: 10, 7: 11, 9: 12}
    cfg.eval_scenes = "shared"
    assert eval_seeds(cfg) == {4: 10, 7: 10, 9: 10}
    summary = _summary(tmp_path, [0.95, 0.93, 0.97], [0.80, 0.82, 0.78])
    text = report.render(summary, probe_md="", analysis_md="")
    setup = _section(text, "Setup")
    assert "evaluation seeds 0..2, one per training seed" in setup and "pools 45 scenes" in setup
    assert "mean ± std over the evaluation seeds" in _section(text, "Results on the pile")
    summary["config"] = {k: v for k, v in CONFIG.items() if k != "eval_scenes"}  # an old run
    text = report.render(summary, probe_md="", analysis_md="")
    assert "evaluation seed 0 (the same scenes for every method)" in _section(text, "Setup")
    assert "over the evaluation seeds" not in text


def test_reproduce_refuses_unknown_eval_scenes(tmp_path, capsys):
    code = reproduce_cli.main(
        ["--eval_scenes=mine", f"--results_dir={tmp_path / 'r'}", f"--output_dir={tmp_path / 'w'}"]
    )
    assert code == 2 and "eval_scenes" in capsys.readouterr().err
    assert not (tmp_path / "w").exists()


def test_the_mirror_averaged_selection_is_named_and_checked(tmp_path):
    config = asdict(ReproduceConfig(flip_average=True))
    assert aggregate.label("mars_td3bc", config) == (
        "MARS-TD3-BC (grasp-map critic, gamma 0, 32 candidates + 3 refinement rounds, "
        "mirror-averaged crops)"
    )
    assert "mirror" not in aggregate.label("mars_td3bc", asdict(ReproduceConfig()))
    for bad in (
        ["--flip_average=true", "--candidates=0", "--refine_iters=0"],
        ["--flip_average=true", "--critic=mlp"],
    ):
        out = tmp_path / "r"
        assert reproduce_cli.main([f"--output_dir={out}", *bad]) != 0
        assert not out.exists()


def test_the_demo_trains_act_small_and_full_scale_takes_reproduces_steps():
    from grasp_mars.experiments.demo import FULL, DemoConfig, reproduce_config

    small = reproduce_config(DemoConfig())
    assert small.lerobot_baselines == ["act_successes"] and small.act_steps == 100
    full = DemoConfig(full=True, lerobot_steps=7)
    for k, v in FULL.items():
        setattr(full, k, v)
    r = reproduce_config(full)
    assert (r.act_steps, r.diffusion_steps) == (ReproduceConfig.act_steps, 2000)
    assert reproduce_config(DemoConfig(lerobot_baselines=[])).lerobot_baselines == []


def test_reproduce_refuses_an_unknown_lerobot_baseline(tmp_path, capsys):
    out = tmp_path / "r"
    flags = [f"--output_dir={out}", "--lerobot_baselines=[act_everything]"]
    assert reproduce_cli.main(flags) == 2
    err = capsys.readouterr().err
    assert "lerobot_baselines must be among" in err and "act_everything" in err
    assert not out.exists()
