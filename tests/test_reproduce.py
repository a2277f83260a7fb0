"""grasp-mars-reproduce and grasp-mars-demo: bad flags refused before any work, the demo preset."""

from __future__ import annotations

import json
from dataclasses import asdict
from pathlib import Path

import pytest
from report_fixtures import (
    CONFIG,
    _section,
    _summary,
)

from grasp_mars.cli import reproduce as reproduce_cli
from grasp_mars.experiments import aggregate, report
from grasp_mars.experiments.reproduce import ReproduceConfig
from grasp_mars.io import UserError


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


def test_per_seed_scenes_pair_each_training_seed_with_its_own_evaluation_seed(tmp_path):
    from grasp_mars.experiments.pipeline import eval_seeds

    cfg = ReproduceConfig(seeds=[4, 7, 9], eval_seed=10)
    assert eval_seeds(cfg) == {4: 10, 7: 11, 9: 12}
    cfg.eval_scenes = "shared"
    assert eval_seeds(cfg) == {4: 10, 7: 10, 9: 10}
    summary = _summary(tmp_path, [0.95, 0.93, 0.97], [0.80, 0.82, 0.78])
    text = report.render(summary, analysis_md="")
    setup = _section(text, "Setup")
    assert "evaluation seeds 0..2, one per training seed" in setup and "pools 45 scenes" in setup
    assert "mean ± std over the evaluation seeds" in _section(text, "Results on the pile")
    summary["config"] = {k: v for k, v in CONFIG.items() if k != "eval_scenes"}  # an old run
    text = report.render(summary, analysis_md="")
    assert "evaluation seed 0 (the same scenes for every method)" in _section(text, "Setup")
    assert "over the evaluation seeds" not in text


def test_reproduce_refuses_unknown_eval_scenes(tmp_path, capsys):
    code = reproduce_cli.main(
        ["--eval_scenes=mine", f"--results_dir={tmp_path / 'r'}", f"--output_dir={tmp_path / 'w'}"]
    )
    assert code == 2 and "eval_scenes" in capsys.readouterr().err
    assert not (tmp_path / "w").exists()


def test_the_mirror_averaged_selection_is_named_and_checked(tmp_path):
    config = asdict(ReproduceConfig(flip_average=True, map_proposals=0, failure_memory=False))
    assert aggregate.label("mars_td3bc", config) == (
        "MARS-TD3-BC (grasp-map critic, gamma 0, 64 candidates + 3 refinement rounds, "
        "mirror-averaged crops)"
    )
    assert aggregate.label("mars_td3bc", asdict(ReproduceConfig())) == (
        "MARS-TD3-BC (grasp-map critic, gamma 0, 64 candidates + 8 map proposals + 3 refinement "
        "rounds, failure memory)"
    )
    assert "mirror" not in aggregate.label("mars_td3bc", asdict(ReproduceConfig()))
    for bad in (
        ["--flip_average=true", "--candidates=0", "--refine_iters=0"],
        ["--flip_average=true", "--critic=mlp"],
    ):
        out = tmp_path / "r"
        assert reproduce_cli.main([f"--output_dir={out}", *bad]) != 0
        assert not out.exists()


def test_reproduce_refuses_an_unknown_lerobot_baseline(tmp_path, capsys):
    out = tmp_path / "r"
    flags = [f"--output_dir={out}", "--lerobot_baselines=[act_everything]"]
    assert reproduce_cli.main(flags) == 2
    err = capsys.readouterr().err
    assert "lerobot_baselines must be among" in err and "act_everything" in err
    assert not out.exists()


def test_the_demo_is_reproduces_preset_and_full_scale_takes_reproduces_steps():
    from dataclasses import fields

    from grasp_mars.experiments.demo import FULL, DemoConfig, apply_full
    from grasp_mars.experiments.pipeline import PipelineConfig

    small = DemoConfig()
    assert isinstance(small, PipelineConfig)
    demo_fields = {f.name for f in fields(DemoConfig)}
    reproduce_fields = {f.name for f in fields(ReproduceConfig)}
    # every pipeline flag is a demo flag; only the report's own two are not
    assert reproduce_fields - demo_fields == {"results_dir", "overwrite_results"}
    # the demo's own: its scale switch and its extra row (the shipped policy)
    assert demo_fields - reproduce_fields == {"full", "pretrained"}
    assert small.eval_intervals == ["random16"] and not small.interval_study
    assert small.lerobot_baselines == ["act_successes"] and small.act_steps == 100
    assert (small.seeds, small.variants, small.packed, small.paper_row) == (
        [0],
        ["mars"],
        False,
        False,
    )
    full = apply_full(DemoConfig(full=True, act_steps=7))
    assert (full.act_steps, full.diffusion_steps) == (ReproduceConfig.act_steps, 2000)
    assert all(getattr(full, k) == v for k, v in FULL.items())
    assert apply_full(DemoConfig(act_steps=7)).act_steps == 7


def test_one_method_table_names_every_row_once():
    from grasp_mars.experiments import aggregate, methods
    from grasp_mars.experiments.lerobot_stages import POLICY_FLAGS
    from grasp_mars.policies.factory import BASELINES, POLICY_TYPES

    rows = methods.METHODS
    assert methods.BASELINE_METHODS == BASELINES
    assert len({r.label for r in rows.values()}) == len(rows)
    assert set(aggregate.CHANGE_METHODS) == set(methods.in_group(methods.CHANGE))
    for name, r in rows.items():
        if r.kind == methods.LEROBOT:
            assert r.policy in POLICY_FLAGS and r.episodes in ("all", "successes"), name
        else:
            assert r.policy in POLICY_TYPES, name
        if r.kind == methods.MARS:
            assert r.latent in methods.VARIANTS, name
        assert not r.reuses or rows[r.reuses].kind == r.kind, name
    assert methods.diagnosed_candidates("mars_td3bc", 32) == 32
    assert methods.diagnosed_candidates("multistep_td3bc", 32) == 0
    assert methods.diagnosed_candidates("td3bc", 32) is None
    assert methods.diagnosed_candidates("mars_td3bc_packed", 32) is None


def test_make_reproduce_runs_the_goals_rows_and_reproduce_full_the_papers_comparison():
    """make reproduce's defaults select the goal's rows (within 2 h); the Makefile's
    reproduce-full flags are FULL_COMPARISON, which adds the paper's other rows."""
    import re
    import shlex
    from pathlib import Path

    import draccus

    from grasp_mars.experiments.methods import selected
    from grasp_mars.experiments.pipeline import FULL_COMPARISON

    assert selected(ReproduceConfig()) == [
        "mars_td3bc", "mars_td3bc_actor", "mars_td3bc_lerobot", "mars_td3bc_fixed_wrist",
        "multistep_td3bc",
        "multistep_td3bc_select", "oracle", "heightmap_oracle",
    ]  # fmt: skip
    make = (Path(__file__).resolve().parents[1] / "Makefile").read_text()
    flags = shlex.split(re.search(r"^FULL_COMPARISON = (.*)$", make, flags=re.M).group(1))
    full = draccus.parse(ReproduceConfig, args=flags)
    assert {k: getattr(full, k) for k in FULL_COMPARISON} == FULL_COMPARISON
    rows = selected(full)
    for row in ("mars_td3bc_no_v", "td3bc", "dense_td3bc", "act_successes", "random"):
        assert row in rows
    assert "reproduce-full: install" in make and "$(FULL_COMPARISON) $(ARGS)" in make


def test_a_configs_flags_select_its_rows():
    from grasp_mars.experiments.methods import selected
    from grasp_mars.experiments.pipeline import FULL_COMPARISON

    every = selected(ReproduceConfig(paper_row=True, **FULL_COMPARISON))
    assert every[:4] == ["mars_td3bc", "mars_td3bc_actor", "mars_td3bc_lerobot",
                         "mars_td3bc_paper"]  # fmt: skip
    assert "mars_td3bc_lerobot" not in selected(ReproduceConfig(lerobot_train=False))
    assert "mars_td3bc_gf" not in every and "act_successes_heightmap" not in every
    assert every[-4:] == ["oracle", "heightmap_oracle", "random_data", "random"]
    few = selected(
        ReproduceConfig(
            candidates=0, refine_iters=0, paper_row=False, pick="depth", pick_jitter_m=0.0,
            variants=["no_v"], baselines=["dense_td3bc"], lerobot_baselines=[],
            grasp_features=True, random_rows=True,
        )
    )  # fmt: skip
    # no actor-alone row without a selection to compare with; gf needs full MARS; the depth
    # pick recorded the data, so it is the random row itself
    assert few == ["dense_td3bc", "mars_td3bc_no_v", "oracle", "heightmap_oracle", "random"]


def _fake_stages(tmp_path, monkeypatch):
    """run_stages with every stage replaced by a recorder: (trained, evals, root), where
    trained holds (folder, type, seed, policy config) and evals (name, ident, eval seed, rerun,
    layout, interval name)."""
    from grasp_mars.experiments import pipeline

    trained, evals = [], []

    def fake_train(out, tcfg, timings=None, name=""):
        trained.append((out.name, tcfg.policy.type, tcfg.seed, tcfg.policy))

    def fake_eval(root, name, spec, ident, rounds, seed, rerun, timings=None, layout="pile",
                  runner=None, interval=None, objects="test"):  # fmt: skip
        iv = interval.name if interval else "fixed16"
        evals.append((name, ident, seed, rerun, layout, iv, objects))
        return root / f"eval_{name}"

    root = tmp_path / "out"
    runs = pipeline.Runs(root / "dataset_x", root / "encoder_y", root / "encoded_z", root / "p")
    monkeypatch.setattr(pipeline, "dataset_stage", lambda *a, **k: runs.data_dir)
    monkeypatch.setattr(
        pipeline, "encoder_stage", lambda *a, **k: (runs.enc_dir, runs.encoded, runs.probe_dir)
    )

    def fake_lerobot_train(out, view, tcfg, timings=None):
        trained.append((out.name, f"lerobot-train {tcfg.policy.type}", tcfg.seed, tcfg.policy))
        return out / "checkpoints" / "last" / "pretrained_model"

    monkeypatch.setattr(pipeline, "train_stage", fake_train)
    monkeypatch.setattr(pipeline, "eval_stage", fake_eval)
    monkeypatch.setattr(pipeline.lerobot_stages, "grasp_mars_train_stage", fake_lerobot_train)
    monkeypatch.setattr(
        pipeline.lerobot_stages,
        "view_stage",
        lambda root, encoded, segments, t=None: root / f"chunks_{segments}",
    )
    return trained, evals, root


def test_run_stages_trains_and_evaluates_each_selected_row_in_folders_named_as_before(
    tmp_path, monkeypatch
):
    """The fixed protocol's recipe (any_interval=false) gives the stage folders the pipeline
    named before the any-interval recipe (so the caches of earlier runs stay valid) and
    evaluates each row as before."""
    from grasp_mars.experiments import pipeline
    from grasp_mars.experiments.stages import key

    trained, evals, root = _fake_stages(tmp_path, monkeypatch)
    cfg = ReproduceConfig(
        output_dir=str(root), seeds=[5], variants=["mars"], baselines=["td3bc", "multistep_td3bc"],
        lerobot_baselines=[], mars_analysis=False, any_interval=False, paper_row=True,
        eval_intervals=[], interval_study=[], latent_dims=[], oracle_intervals=[], unseen=False,
        grasp_map_global="state_action", random_rows=True, grasp_map_channels=16,
        lerobot_train=False,
    )  # fmt: skip
    pipeline.run_stages(cfg, pipeline.Timings())
    fields = {"encoder_states": cfg.mars_encoder_states, "kl_weight": cfg.mars_kl_weight}
    mars = f"mars_mars_{key(d='encoded_z', steps=cfg.mars_steps, seed=5, f=fields)}"
    seq = {"grasp_map": True, "discount": 0.0}
    common = {"steps": cfg.td3bc_steps, "seed": 5, "a": 2.5}
    head = f"mars_td3bc_mars_{key(u=mars, **common, f=seq)}"
    paper = f"mars_td3bc_mars_{key(u=mars, **common)}"
    assert [t[:3] for t in trained] == [
        (mars, "mars", 5),
        (head, "mars_td3bc", 5),
        (paper, "mars_td3bc", 5),
        (f"td3bc_{key(u='encoded_z', **common)}", "td3bc", 5),
        (f"multistep_td3bc_{key(u='encoded_z', **common, **seq)}", "multistep_td3bc", 5),
    ]
    assert not any(t[3].robot_state for t in trained)
    evals = [e[:5] for e in evals]
    learned = [e for e in evals if e[0].startswith(("mars", "td3bc", "multistep"))]
    assert learned[:5] == [
        ("mars_td3bc", f"{head}_c64_r3_m8_mem", 0, True, "pile"),
        ("mars_td3bc_actor", f"{head}_c0", 0, False, "pile"),
        ("mars_td3bc_packed", f"{head}_c64_r3_m8_mem", 0, False, "packed"),
        ("mars_td3bc_paper", paper, 0, True, "pile"),
        ("td3bc", learned[4][1], 0, True, "pile"),
    ]
    scripted = [e[0] for e in evals[:8]]
    assert scripted == [
        f"{m}{p}" for m in ("oracle", "heightmap_oracle", "random_data", "random")
        for p in ("", "_packed")
    ]  # fmt: skip
    assert [e[3] for e in evals[:8]] == [True, False] * 4  # replays of the pile only
    assert not any("_unseen" in e[0] for e in evals)  # unseen=false: no unseen family


def test_the_unseen_family_rows_are_evaluated_on_its_objects_under_every_interval(
    tmp_path, monkeypatch
):
    """unseen (default true): the headline, the oracle and the heightmap rule also on the
    unseen family, pile and packed, under every eval interval, as NAME_unseen(_packed)@..., with
    --scene.objects=unseen; the equal-selection row reuses multistep TD3-BC's folder."""
    from grasp_mars.experiments import pipeline

    trained, evals, root = _fake_stages(tmp_path, monkeypatch)
    cfg = ReproduceConfig(
        output_dir=str(root), seeds=[5], variants=["mars", "fixed_wrist"],
        baselines=["multistep_td3bc"], lerobot_baselines=[], mars_analysis=False,
        interval_study=[], latent_dims=[], oracle_intervals=[],
    )  # fmt: skip
    pipeline.run_stages(cfg, pipeline.Timings())
    by = {e[0]: e for e in evals}
    for m in ("mars_td3bc", "oracle", "heightmap_oracle"):
        for suffix in ("_unseen", "_unseen_packed"):
            for iv in ("", "@random16"):
                e = by[f"{m}{suffix}{iv}"]
                assert e[6] == "unseen" and e[4] == ("packed" if "packed" in suffix else "pile")
                assert e[5] == ("random16" if iv else "fixed16") and not e[3]
    assert not any(e[0].startswith(("random", "multistep", "mars_td3bc_fixed")) and e[6] ==
                   "unseen" for e in evals)  # fmt: skip
    assert by["mars_td3bc_packed@random16"][4] == "packed"  # packed under every interval
    # multistep TD3-BC trained once, evaluated as itself and with the headline's selection
    assert [t[1] for t in trained].count("multistep_td3bc") == 1
    plain, select = by["multistep_td3bc"], by["multistep_td3bc_select"]
    assert select[1] == plain[1] + "_c64_r3_m8_mem"
    # the paper's hand: MARS with (x, y, z, gripper) waypoints under the any-interval recipe
    wrist = [t[3] for t in trained if t[1] == "mars" and t[3].action_dim == 4]
    assert len(wrist) == 1 and wrist[0].robot_state and wrist[0].segments == "plan"
    # every MARS of the recipe at its KL weight, not MarsConfig's 0.5
    assert {t[3].kl_weight for t in trained if t[1] == "mars"} == {0.1}
    assert "mars_td3bc_fixed_wrist" in by and "mars_td3bc_fixed_wrist_unseen" not in by
    # the recipe's grasp-map critic: the grasp's value alone, no global MLP beside it
    seq = [t[3] for t in trained if t[1] in ("mars_td3bc", "multistep_td3bc")]
    assert seq and all(t.grasp_map and t.grasp_map_global == "none" for t in seq)


def test_the_any_interval_recipe_trains_every_row_for_it_and_evaluates_it_at_every_interval(
    tmp_path, monkeypatch
):
    """The default recipe: MARS learns plans with the arm state and the gripper, the TD3-BC
    rows read the arm state and output the gripper, the sequence rows follow their plans; every
    pile row is also evaluated under U{1..16} (NAME@random16); the headline trains every seed,
    the other rows the comparison seeds; the studies run on the first seed."""
    from grasp_mars.experiments import pipeline

    trained, evals, root = _fake_stages(tmp_path, monkeypatch)
    cfg = ReproduceConfig(
        output_dir=str(root), seeds=[5, 6], variants=["mars", "no_v"],
        baselines=["td3bc", "multistep_td3bc"], lerobot_baselines=[], mars_analysis=False,
        interval_study=["fixed8", "random16"], latent_dims=[4, 8], packed=False,
        study_rows=["oracle", "mars_td3bc", "multistep_td3bc"], oracle_intervals=["fixed8"],
        random_rows=True,
    )  # fmt: skip
    pipeline.run_stages(cfg, pipeline.Timings())
    by = {}
    for _folder, kind, seed, policy in trained:
        by.setdefault((kind, seed), []).append(policy)
    # the headline's two seeds; no_v, the baselines and the latent study's seed 5 only
    assert len(by["mars", 5]) == 3 and len(by["mars", 6]) == 1
    assert len(by["mars_td3bc", 5]) == 3 and len(by["mars_td3bc", 6]) == 1
    assert ("td3bc", 6) not in by and ("multistep_td3bc", 6) not in by
    for m in by["mars", 5]:
        assert (m.segments, m.robot_state, m.action_dim) == ("plan", True, 5)
    assert sorted(m.latent_dim for m in by["mars", 5]) == [4, 8, 8]
    for t in by["mars_td3bc", 5] + by["multistep_td3bc", 5]:
        assert (t.segments, t.robot_state, t.execution) == ("plan", True, "follow")
    (single,) = by["td3bc", 5]
    assert (single.robot_state, single.gripper, single.execution) == (True, True, "replace")
    assert by["multistep_td3bc", 5][0].gripper
    # names: NAME@INTERVAL; the protocol's row has none
    names = [(e[0], e[2]) for e in evals]
    for m in ("mars_td3bc", "mars_td3bc_actor", "mars_td3bc_no_v", "td3bc", "multistep_td3bc"):
        assert (m, 0) in names and (f"{m}@random16", 0) in names, m
    assert ("mars_td3bc@random16", 1) in names and ("mars_td3bc_no_v", 1) not in names
    assert ("td3bc@random16", 1) not in names
    # the oracle meets every seed's scenes, the other scripted rows the comparison seeds'
    assert {s for n, s in names if n == "oracle@random16"} == {0, 1}
    assert {s for n, s in names if n == "oracle"} == {0}  # the protocol: the comparison seed's
    assert {s for n, s in names if n == "random@random16"} == {0}
    # the oracle under fixed 8 at full rounds on every seed's scenes (the goal's ceiling)
    assert [s for n, s in names if n == "oracle@fixed8"] == [0, 1]
    assert not any(e[0] == "oracle@fixed8" and e[1] != "oracle" for e in evals)
    # the interval study: what is not evaluated already, on the first seed's scenes
    study = [n for n, s in names if n.endswith("@fixed8") and n != "oracle@fixed8"]
    assert study == ["mars_td3bc@fixed8", "multistep_td3bc@fixed8"]
    assert names.count(("mars_td3bc@random16", 0)) == 1
    # the latent study: size 4 trained, 8 is the headline itself
    assert [n for n, s in names if n.startswith("mars_td3bc_z")] == ["mars_td3bc_z4@random16"]
    study_evals = [e for e in evals if e[0] in study or "_z4" in e[0]]
    assert study_evals and not any(e[3] for e in study_evals)  # no replays
    # the headline trained by lerobot-train: the first seed, the headline's MARS and settings
    (lt,) = [t for t in trained if t[1] == "lerobot-train mars_td3bc"]
    head = [t for t in trained if t[1] == "mars_td3bc" and t[2] == 5][0]
    assert (
        lt[2] == 5
        and lt[3] == head[3]
        and lt[0] == head[0].replace("mars_td3bc_mars", "mars_td3bc_lerobot")
    )
    rows = [e for e in evals if e[0].startswith("mars_td3bc_lerobot")]
    assert [(e[0], e[1], e[2], e[3]) for e in rows] == [
        ("mars_td3bc_lerobot", f"{lt[0]}_c64_r3_m8_mem", 0, False),
        ("mars_td3bc_lerobot@random16", f"{lt[0]}_c64_r3_m8_mem", 0, False),
    ]


@pytest.mark.parametrize(
    "flag",
    ["--eval_intervals=[random17]", "--dataset_intervals=[often]", "--interval_study=[fixed0]",
     "--comparison_seeds=4", "--latent_dims=[0]", "--study_rows=[td3bc]"],
)  # fmt: skip
def test_bad_interval_flags_are_refused_before_any_work(tmp_path, capsys, flag):
    out = tmp_path / "w"
    code = reproduce_cli.main([flag, f"--results_dir={tmp_path / 'r'}", f"--output_dir={out}"])
    assert code == 2 and len(capsys.readouterr().err.strip().splitlines()) == 1, flag
    assert not out.exists()


def test_the_demo_replays_the_shipped_policy_under_random_intervals(tmp_path):
    """The demo's intermittent-control rows: the shipped policy for a round under the
    protocol and one under random intervals U{1..16} (observed many times in the round,
    wherever the arm is), each with a replay, cached by its interval (a second call reuses
    them)."""
    from grasp_mars.experiments.demo import PRETRAINED, DemoConfig, _pretrained, row_label
    from grasp_mars.experiments.stages import Timings

    cfg = DemoConfig(output_dir=str(tmp_path), workers=1, rounds=1)
    rows = _pretrained(cfg, Timings())
    assert [r["method"] for r in rows] == [PRETRAINED, f"{PRETRAINED}@random16"]
    fixed, rand = (json.loads((Path(r["eval"]) / "eval_info.json").read_text()) for r in rows)
    assert fixed["config"]["interval"]["kind"] == "fixed"
    assert (rand["config"]["interval"]["kind"], rand["config"]["interval"]["max"]) == (
        "random",
        16,
    )
    (f,), (r,) = fixed["per_round"], rand["per_round"]
    assert f["interval"] == "fixed16" and r["interval"] == "random16"
    assert r["interactions"] > f["interactions"]  # observed more often than every 16
    for row in rows:
        assert (Path(row["eval"]) / "replays" / "round_000.rrd").is_file()
    assert [r["eval"] for r in _pretrained(cfg, Timings())] == [r["eval"] for r in rows]
    assert row_label(rows[1]["method"], cfg).endswith("(full scale), U{1..16}")


def test_the_selection_passes_map_proposals_and_the_failure_memory():
    """The recipe's SELECT rows act with its candidates, refinement, map proposals and failure
    memory (each in the evaluation's name); without candidates or proposals there is nothing to
    remember, and proposals need the grasp-map critic."""
    from grasp_mars.experiments.pipeline import check, selection

    fields, suffix = selection(ReproduceConfig())
    assert fields == {
        "candidates": 64, "refine_iters": 3, "map_proposals": 8, "failure_memory": True
    }  # fmt: skip
    assert suffix == "_c64_r3_m8_mem"
    fields, suffix = selection(ReproduceConfig(candidates=0, refine_iters=0, map_proposals=0))
    assert fields == {"candidates": 0, "refine_iters": 0} and suffix == ""
    fields, suffix = selection(ReproduceConfig(candidates=0, refine_iters=1, failure_memory=False))
    assert fields == {"candidates": 0, "refine_iters": 1, "map_proposals": 8}
    assert suffix == "_c0_r1_m8"
    with pytest.raises(UserError, match="map_proposals needs the grasp_map critic"):
        check(ReproduceConfig(critic="mlp"))
    with pytest.raises(UserError, match="map_proposals must be >= 0"):
        check(ReproduceConfig(map_proposals=-1))


def test_the_grasp_map_trunks_channels_reach_every_sequence_row_and_rename_its_folder(
    tmp_path, monkeypatch
):
    """--grasp_map_channels trains every grasp-map critic (MARS-TD3-BC, the 3-d hand, multistep
    TD3-BC) with that trunk, in folders named apart from the default's."""
    from grasp_mars.experiments import pipeline

    trained, _, root = _fake_stages(tmp_path, monkeypatch)
    small = dict(output_dir=str(root), seeds=[5], mars_analysis=False, packed=False, unseen=False)
    pipeline.run_stages(ReproduceConfig(**small), pipeline.Timings())  # the recipe's 8
    narrow = {name: policy for name, kind, _, policy in trained if kind != "mars"}
    assert narrow and all(p.grasp_map_channels == 8 for p in narrow.values())
    trained.clear()
    pipeline.run_stages(ReproduceConfig(**small, grasp_map_channels=16), pipeline.Timings())
    wide = {name: policy for name, kind, _, policy in trained if kind != "mars"}
    assert all(p.grasp_map_channels == 16 for p in wide.values())
    assert len(wide) == len(narrow) and not set(wide) & set(narrow)
