"""The reproduction report: its arithmetic, its markdown on a small fixture, and the
reproduce command's refusals."""

import json
from dataclasses import asdict
from pathlib import Path

import draccus
import numpy as np
import pytest

from grasp_mars.cli import reproduce as reproduce_cli
from grasp_mars.data.encode import EncoderPath
from grasp_mars.data.generate import GenerateConfig
from grasp_mars.data.loading import DatasetSpec
from grasp_mars.evaluation import diagnostics
from grasp_mars.evaluation.encoder_probe import ProbeEncoderConfig
from grasp_mars.evaluation.evaluate import EvalConfig
from grasp_mars.evaluation.mars_analysis import AnalyzeMarsConfig, PolicyPath
from grasp_mars.experiments import aggregate, figures, report
from grasp_mars.experiments.reproduce import ReproduceConfig
from grasp_mars.experiments.stages import Runs, policy_config
from grasp_mars.io import config_to_dict, write_json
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
    return aggregate.aggregate_methods(evals)


def test_goal_check_needs_the_level_and_the_lead(tmp_path):
    methods = _methods(tmp_path, [0.95, 0.93, 0.97], [0.80, 0.82, 0.78])
    assert methods["mars_td3bc"]["gsr"]["mean"] == pytest.approx(0.95)
    assert methods["mars_td3bc"]["gsr"]["std"] == pytest.approx(0.02)
    g = aggregate.goal_check(methods)
    assert g["met"] and g["gsr"]["best_baseline"] == "multistep_td3bc"
    assert g["gsr"]["lead"] == pytest.approx(0.15)
    # the oracle is a ceiling, not a baseline to beat
    assert all(g[m]["best_baseline"] != "oracle" for m in aggregate.METRICS)


def test_goal_check_fails_on_a_small_lead_or_a_low_level(tmp_path):
    g = aggregate.goal_check(_methods(tmp_path / "a", [0.95] * 3, [0.90] * 3))
    assert not g["met"] and g["gsr"]["reaches_goal"] and not g["gsr"]["leads_by_margin"]
    g = aggregate.goal_check(_methods(tmp_path / "b", [0.50] * 3, [0.10] * 3))
    assert not g["met"] and g["gsr"]["short_of_goal"] == pytest.approx(0.40)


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


def test_goal_check_without_baselines_has_no_lead(tmp_path):
    evals = [
        {
            "method": "mars_td3bc",
            "seed": 0,
            "dir": "p",
            "eval": _eval(tmp_path, "m", 0.95, 0.95, 0.95),
        }
    ]
    g = aggregate.goal_check(aggregate.aggregate_methods(evals))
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


def _summary(tmp_path, mars: list[float], baseline: list[float]) -> dict:
    methods = _methods(tmp_path, mars, baseline)
    cfg = ReproduceConfig(seeds=[0, 1, 2], dataset_rounds=12, alpha=10.0)
    keep = ("label", "seeds", "gsr", "dr", "msr", "mean_jerk_m_s3", "time_per_object_s", "rounds")
    return {
        "methods": {m: {k: r[k] for k in keep} for m, r in methods.items()},
        "goal": aggregate.goal_checks(methods),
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
        "config": {k: getattr(cfg, k) for k in cfg.__dataclass_fields__},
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
    # main table: label, seeds, rounds, GSR, DR, MSR, jerk, s per object
    assert _row(text, "MARS-TD3-BC")[:6] == ["MARS-TD3-BC", "3", "15", *["0.950 ± 0.020"] * 3]
    assert _row(text, "Multistep TD3-BC")[3] == "0.800 ± 0.020"
    assert _row(text, "oracle (privileged, ceiling)")[1:4] == ["-", "15", "1.000 ± 0.000"]
    # the MARS-TD3-BC row comes before the baseline's, the oracle after both
    assert (
        text.index("| MARS-TD3-BC |") < text.index("| Multistep TD3-BC |") < text.index("| oracle")
    )
    abl = ["1.30 ± 0.07", "0.150 ± 0.071", "0.950 ± 0.020"]
    assert _row(text, "mars", "Ablation")[1:4] == abl
    assert "Goal met: **MARS-TD3-BC: yes**." in text
    gsr_goal = [ln for ln in text.splitlines() if ln.startswith("| MARS-TD3-BC | GSR |")][0]
    assert "| 0.950 | yes | Multistep TD3-BC 0.800 | +0.150 | yes |" in gsr_goal
    # diagnostics: the diagnosed policy's row, the skipped one listed with its reason
    diag = _row(text, "MARS-TD3-BC", "Diagnostics")
    assert diag[1:8] == [
        "0.612 / 0.534",
        "4.8 (4.9)",
        "4.8 / 1.7 / 4.9",
        "0.125",
        "0.031",
        "0.4",
        "3.3",
    ]
    assert "42 held-out interactions" in text
    assert f"Not diagnosed: Multistep TD3-BC ({SKIPPED})" in text
    # setup from the recorded config, inputs passed through
    assert "alpha 10.0" in text and "Training seeds [0, 1, 2]" in text
    assert "12 random-policy rounds" in text and "1,234 frames" in text
    assert "We found X." in text and "| probe |" in text
    assert "not copied: 25.0 MB > 20.0 MB" in text
    assert "(no replays)" in text


def test_render_says_when_the_goal_is_not_met_and_folds_other_seeds(tmp_path):
    summary = _summary(tmp_path, [0.50] * 3, [0.10] * 3)
    summary["diagnostics_skipped"] = {}
    text = report.render(summary)
    assert "Goal met: **MARS-TD3-BC: no**." in text
    gsr_goal = [ln for ln in text.splitlines() if ln.startswith("| MARS-TD3-BC | GSR |")][0]
    assert "| 0.500 | no (short by 0.400) |" in gsr_goal and gsr_goal.endswith("| +0.400 | yes |")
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


# ---- write_report on tiny fake stage folders with real records --------------------------------
def _train_record(cfg) -> dict:
    """What grasp_mars.training.loop.run writes to train_config.json."""
    return json.loads(json.dumps(draccus.encode(cfg), default=str))


def _log(folder: Path, keys: tuple[str, ...]) -> None:
    rows = [{"step": s, **{k: 1.0 / s for k in keys}} for s in (10, 20, 30)]
    (folder / "train_log.jsonl").write_text("".join(json.dumps(r) + "\n" for r in rows))


def _fake_run(root: Path) -> tuple[ReproduceConfig, Runs]:
    """The folders of a 2-seed run (MARS, MARS-TD3-BC, multistep TD3-BC, oracle, random),
    each with the record its command writes, and made-up results."""
    cfg = ReproduceConfig(
        output_dir=str(root),
        results_dir=str(root / "results"),
        dataset_rounds=12,
        seeds=[0, 1],
        variants=["mars"],
        baselines=["multistep_td3bc"],
        candidates=0,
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

    def evaluate(method: str, seed, policy_dir: Path | None, gsr: float) -> None:
        out = root / f"eval_{method}_{seed}"
        out.mkdir()
        spec = PolicySpec(path=str(policy_dir)) if policy_dir else PolicySpec(type=method)
        ecfg = EvalConfig(policy=spec, rounds=2, output_dir=str(out))
        agg = {"gsr": gsr, "dr": gsr, "msr": 0.6, "rounds": 2, "eval_s": 10.0}
        info = {"aggregated": agg, "per_round": [], "config": config_to_dict(ecfg)}
        write_json(out / "eval_info.json", info | {"versions": {"torch": "2.10.0"}})
        policy = str(policy_dir) if policy_dir else None
        runs.evals.append({"method": method, "seed": seed, "dir": policy, "eval": str(out)})

    evaluate("oracle", None, None, 0.93)
    evaluate("random", None, None, 0.76)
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
            if kind == "mars_td3bc":
                (p / "mars").mkdir()
                (p / "mars" / "model.safetensors").write_bytes(b"1" * 100)
            evaluate(kind, seed, p, gsr)
    return cfg, runs


def test_write_report_quotes_each_stages_recorded_config(tmp_path, monkeypatch, capsys):
    def fake_diagnostics(policy_dir, encoded):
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
    assert list(stages)[:6] == [
        (None, "dataset"),
        (None, "encoder"),
        (None, "encoded dataset"),
        (None, "encoder probe"),
        (None, "eval oracle"),
        (None, "eval random"),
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
    assert stages[(None, "dataset")] == (
        f"grasp-mars-generate --output_dir={root}/dataset_d --rounds=12 --workers=2 "
        "--policy.random.pick=depth"
    )
    assert stages[(None, "eval random")] == (
        f"grasp-mars-eval --policy.type=random --rounds=2 --output_dir={root}/eval_random_None"
    )
    assert summary["commands"]["reproduce"] == (
        f"grasp-mars-reproduce --output_dir={root} --results_dir={root}/results "
        "--dataset_rounds=12 --mars_steps=30 --td3bc_steps=40 --alpha=10.0 --seeds=[0,1] "
        "--variants=[mars] --baselines=[multistep_td3bc] --candidates=0 --rounds=2"
    )
    commands = text[text.index("## Commands") :]
    details = commands.index("<details><summary>training seed 1 (")
    assert (
        commands.index(stages[(0, "mars_td3bc")])
        < details
        < commands.index(stages[(1, "mars_td3bc")])
    )

    # numbers, the skipped diagnostic, figures and the pretrained copy
    assert _row(text, "MARS-TD3-BC")[1:4] == ["2", "2", "0.250 ± 0.071"]
    assert "Goal met: **MARS-TD3-BC: no**." in text
    assert summary["diagnostics_skipped"] == {"multistep_td3bc": SKIPPED}
    assert f"Not diagnosed: Multistep TD3-BC ({SKIPPED})" in text
    assert "diagnostics of multistep_td3bc skipped" in capsys.readouterr().out
    for f in ("comparison", "learning_curves", "mars_learning_curves", "tsne_mars"):
        assert (results / "figures" / f"{f}.png").is_file(), f
    assert (results / "pretrained" / "mars_td3bc" / "mars" / "model.safetensors").is_file()
    assert set(summary["pretrained_mb"]) == {"encoder", "mars", "mars_td3bc"}
