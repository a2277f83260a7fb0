"""The reproduction report's arithmetic and the reproduce command's refusals."""

import json

import numpy as np
import pytest

from grasp_mars import report
from grasp_mars.cli import reproduce as reproduce_cli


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
    r = report.mean_std([0.2, 0.4, 0.6])
    assert r["mean"] == pytest.approx(0.4) and r["std"] == pytest.approx(0.2)
    assert report.mean_std([0.7]) == {"mean": 0.7, "std": 0.0, "per_seed": [0.7]}


def _methods(tmp_path, mars: list[float], baseline: list[float]) -> dict:
    evals = []
    for s, (m, b) in enumerate(zip(mars, baseline, strict=True)):
        evals.append(
            {
                "method": "mars_td3bc",
                "seed": s,
                "dir": "p",
                "eval": _eval(tmp_path, f"m{s}", m, m, m),
            }
        )
        evals.append(
            {
                "method": "multistep_td3bc",
                "seed": s,
                "dir": "q",
                "eval": _eval(tmp_path, f"b{s}", b, b, b),
            }
        )
    evals.append(
        {"method": "oracle", "seed": None, "dir": None, "eval": _eval(tmp_path, "o", 1.0, 1.0, 1.0)}
    )
    return report.aggregate_methods(evals)


def test_goal_check_needs_the_level_and_the_lead(tmp_path):
    methods = _methods(tmp_path, [0.95, 0.93, 0.97], [0.80, 0.82, 0.78])
    assert methods["mars_td3bc"]["gsr"]["mean"] == pytest.approx(0.95)
    assert methods["mars_td3bc"]["gsr"]["std"] == pytest.approx(0.02)
    g = report.goal_check(methods)
    assert g["met"] and g["gsr"]["best_baseline"] == "multistep_td3bc"
    assert g["gsr"]["lead"] == pytest.approx(0.15)
    # the oracle is a ceiling, not a baseline to beat
    assert all(g[m]["best_baseline"] != "oracle" for m in report.METRICS)


def test_goal_check_fails_on_a_small_lead_or_a_low_level(tmp_path):
    g = report.goal_check(_methods(tmp_path / "a", [0.95] * 3, [0.90] * 3))
    assert not g["met"] and g["gsr"]["reaches_goal"] and not g["gsr"]["leads_by_margin"]
    g = report.goal_check(_methods(tmp_path / "b", [0.50] * 3, [0.10] * 3))
    assert not g["met"] and g["gsr"]["short_of_goal"] == pytest.approx(0.40)


def test_the_command_line_lists_only_changed_flags():
    cfg = reproduce_cli.ReproduceConfig(dataset_rounds=40, seeds=[0, 1], overwrite_results=True)
    assert report._command(cfg) == "grasp-mars-reproduce --dataset_rounds=40 --seeds=[0,1]"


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
    assert report.auc(np.array([0.1, 0.2, 0.8, 0.9]), np.array([0, 0, 1, 1])) == 1.0
    assert report.auc(np.array([0.9, 0.8, 0.2, 0.1]), np.array([0, 0, 1, 1])) == 0.0
    assert report.auc(np.array([0.5, 0.5, 0.5, 0.5]), np.array([0, 1, 0, 1])) == 0.5
    # one of the two positives above both negatives, the other between them
    assert report.auc(np.array([0.1, 0.3, 0.2, 0.9]), np.array([0, 0, 1, 1])) == 0.75
    assert np.isnan(report.auc(np.array([0.1, 0.2]), np.array([1, 1])))


def test_goal_check_without_baselines_has_no_lead(tmp_path):
    evals = [
        {
            "method": "mars_td3bc",
            "seed": 0,
            "dir": "p",
            "eval": _eval(tmp_path, "m", 0.95, 0.95, 0.95),
        }
    ]
    g = report.goal_check(report.aggregate_methods(evals))
    assert g["gsr"]["best_baseline"] is None and not g["met"]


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
    assert set(report.MARS_CURVE_KEYS) <= logged
