"""summary.json collected from a run's folders: every stage's recorded command, the lerobot rows."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from report_fixtures import (
    DIAG,
    HEADLINE_8_2,
    SCRIPTED,
    SKIPPED,
    _fake_run,
    _row,
    _section,
)

from grasp_mars.analysis import diagnostics
from grasp_mars.experiments import report
from grasp_mars.experiments import summary as summary_mod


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
    summary = summary_mod.write_report(cfg, results, runs, {"dataset": 30.0})
    text = (results / "REPORT.md").read_text()
    # REPORT.md is summary.json rendered: re-rendering the written file gives the same text
    saved = json.loads((results / "summary.json").read_text())
    assert report.render(saved) == text
    # the headline trained by lerobot-train: paired with seed 0, costed, not diagnosed
    (lt,) = summary["lerobot_train"]["rows"]
    assert lt["gsr_diff"] == pytest.approx(0.28 - 0.30) and summary["lerobot_train"]["met"]
    assert "## MARS-TD3-BC trained by lerobot-train" in text and "| 0.300 / 0.300 |" in text
    assert summary["training"]["rows"]["mars_td3bc_lerobot"]["trained_by"] == "lerobot-train"
    assert "pretrained_model" not in [name for name, _ in calls]  # (its folder, and ACT's)
    assert saved["encoder_probe"]["table_md"] == (runs.probe_dir / "probe_table.md").read_text()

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
        f"grasp-mars-reproduce --output_dir={root} "
        "--dataset_rounds=12 --mars_steps=30 --td3bc_steps=40 --alpha=10.0 --seeds=[0,1] "
        "--variants=[mars] --random_rows=true --candidates=8 --refine_iters=2 --rounds=2 "
        f"--lerobot_baselines=[act_successes] --results_dir={root}/results"
    )
    commands = text[text.index("## Commands") :]
    details = commands.index("<details><summary>training seed 1 (")
    assert (
        commands.index(stages[(0, "mars_td3bc")])
        < details
        < commands.index(stages[(1, "mars_td3bc")])
    )

    # numbers: the pile and the packed layout in their own tables
    headline = HEADLINE_8_2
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
    from grasp_mars.analysis import grasp_points

    monkeypatch.setattr(diagnostics, "policy_diagnostics", lambda *a, **k: DIAG)
    cfg, runs = _fake_run(tmp_path / "work")
    seen = []
    point = {"nearest_object_xy_cm": 3.9, "within_1_5cm": 0.08,
             "error_to_recorded_successes_cm": 4.5, "xy_spread_cm": 0.0}  # fmt: skip

    def fake_points(dataset, encoded, folders):
        seen.append((dataset, encoded, folders))
        rec = point | {"xy_spread_cm": 7.2}
        return {"held_out_interactions": 240, "recorded": rec, **{str(f): point for f in folders}}

    monkeypatch.setattr(grasp_points, "lerobot_grasp_points", fake_points)
    summary = summary_mod.write_report(cfg, Path(cfg.results_dir), runs, {"lerobot_train": 300.0})
    text = (Path(cfg.results_dir) / "REPORT.md").read_text()
    act = "ACT (lerobot, successes only)"
    act_dir = next(e["dir"] for e in runs.evals if e["method"] == "act_successes")
    assert seen == [(runs.data_dir, runs.encoded, [act_dir])]  # one folder per row
    assert summary["lerobot_grasp_points"]["rows"] == {"act_successes": point}
    where = _section(text, "Where lerobot's policies grasp")
    assert "240 held-out interactions" in where
    assert _row(text, act, "Where lerobot")[1:] == ["3.90", "0.08", "4.50", "0.00"]
    assert _row(text, "recorded picks", "Where lerobot")[4] == "7.20"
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
