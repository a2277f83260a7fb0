"""The one-seed pipeline changes of results/analysis.md: their settings, which are rerun, and
the table quoting each one's recorded reproduce config."""

from __future__ import annotations

import json
from dataclasses import asdict

from grasp_mars.experiments import commands, experiments_table
from grasp_mars.experiments.reproduce import ReproduceConfig


def _summary(cfg: ReproduceConfig, methods: dict[str, float]) -> dict:
    return {
        "config": asdict(cfg),  # as the report records it
        "methods": {
            m: {"label": m.upper(), **{k: {"per_seed": [v, 0.9]} for k in ("gsr", "dr", "msr")}}
            for m, v in methods.items()
        },
    }


def test_each_experiment_is_the_first_seed_with_one_change(tmp_path):
    cfg = experiments_table.experiment_config("alpha10", tmp_path, "outputs/reproduce")
    assert (cfg.alpha, cfg.seeds, cfg.variants, cfg.baselines) == (10.0, [0], ["mars"], [])
    assert (cfg.rerun, cfg.paper_row, cfg.packed) == (False, False, False)
    assert cfg.results_dir == str(tmp_path / "alpha10")
    # everything else is the headline's: its critic, gamma, candidates and refinement
    base = ReproduceConfig()
    headline = (base.critic, base.discount, base.candidates, base.refine_iters, base.pick)
    assert (cfg.critic, cfg.discount, cfg.candidates, cfg.refine_iters, cfg.pick) == headline
    gf = experiments_table.experiment_config("grasp_features", tmp_path, "o")
    assert gf.grasp_features and gf.alpha == ReproduceConfig.alpha
    depth = experiments_table.experiment_config("depth_data", tmp_path, "o")
    assert (depth.pick, depth.pick_jitter_m, depth.critic) == ("depth", 0.0, base.critic)
    half = experiments_table.experiment_config("half_data", tmp_path, "o")
    assert half.dataset_rounds == ReproduceConfig.dataset_rounds // 2


def test_no_experiment_names_a_row_the_pipeline_no_longer_writes():
    """The rows of the old 16-candidate experiment (mars_td3bc_c16, _gf_c16) are gone: every
    experiment's rows are among the methods reproduce evaluates."""
    from grasp_mars.experiments.methods import METHODS as LABELS

    for name, exp in experiments_table.EXPERIMENTS.items():
        assert set(exp.methods) <= set(LABELS), name
    assert set(experiments_table.MAIN_ROWS) <= set(LABELS)


def test_only_missing_experiments_run(tmp_path, monkeypatch):
    ran = []
    monkeypatch.setattr(experiments_table, "reproduce", lambda cfg: ran.append(cfg.results_dir))
    (tmp_path / "bc_only").mkdir()
    (tmp_path / "bc_only" / "REPORT.md").write_text("done")
    cfg = experiments_table.ExperimentsConfig(root=str(tmp_path), run=True)
    experiments_table.run_experiments(cfg)
    names = [r.rsplit("/", 1)[1] for r in ran]
    assert names == [n for n in experiments_table.EXPERIMENTS if n != "bc_only"]
    assert len(names) == len(experiments_table.EXPERIMENTS) - 1


def test_the_table_quotes_each_experiments_recorded_config(tmp_path):
    main = tmp_path / "summary.json"
    main_methods = {"mars_td3bc": 0.241, "mars_td3bc_paper": 0.3, "td3bc": 0.1}
    main.write_text(json.dumps(_summary(ReproduceConfig(), main_methods)))
    cfg = experiments_table.experiment_config("alpha10", tmp_path, "outputs/reproduce")
    (tmp_path / "alpha10").mkdir()
    (tmp_path / "alpha10" / "summary.json").write_text(
        json.dumps(_summary(cfg, {"mars_td3bc": 0.122, "td3bc": 0.5}))
    )
    lines = experiments_table.table(tmp_path, main).splitlines()
    assert lines[2] == (
        "| none (main run, first seed) | MARS_TD3BC | 0.241 | 0.241 | 0.241 | `make reproduce` |"
    )
    assert lines[3].startswith("| none (main run, first seed) | MARS_TD3BC_PAPER | 0.300 |")
    assert len(lines) == 5  # the td3bc rows are not what alpha10 changes
    cells = [c.strip() for c in lines[4].strip("|").split("|")]
    assert cells[:5] == ["alpha = 10", "MARS_TD3BC", "0.122", "0.122", "0.122"]
    line = cells[5].strip("`")
    assert "--alpha=10.0" in line.split() and "--baselines=[]" in line.split()
    _, back = commands.parse(line, ReproduceConfig)
    assert back == cfg
