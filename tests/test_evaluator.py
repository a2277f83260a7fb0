"""The evaluator: protocol details, Rerun replays read back, the comparison command."""

from __future__ import annotations

import json

import numpy as np
import pytest

from grasp_mars.cli import compare as compare_cli
from grasp_mars.cli import eval as eval_cli
from grasp_mars.cli import replay as replay_cli
from grasp_mars.rollout.loop import EVAL_STREAM, round_rngs

SMALL = ["--scene.num_objects=2", "--interactions=2"]


def test_evaluation_rounds_never_repeat_generation_rounds():
    for seed in range(3):
        for i in range(3):
            gen = round_rngs(seed, i, 3)[0].random(4)
            ev = round_rngs(seed, i, 3, stream=EVAL_STREAM)[0].random(4)
            assert not np.allclose(gen, ev)
    # and streams stay stable when more are asked for
    a = round_rngs(0, 1, 2, stream=EVAL_STREAM)[1].random(3)
    assert np.array_equal(a, round_rngs(0, 1, 3, stream=EVAL_STREAM)[1].random(3))


@pytest.fixture(scope="module")
def oracle_eval(tmp_path_factory):
    out = tmp_path_factory.mktemp("ev") / "oracle"
    assert eval_cli.main(["--rounds=2", *SMALL, "--rerun=true", f"--output_dir={out}"]) == 0
    return out


def test_eval_info_has_the_protocol_and_the_new_metrics(oracle_eval):
    info = json.loads((oracle_eval / "eval_info.json").read_text())
    assert info["config"]["scene"]["objects"] == "test" and info["config"]["rounds"] == 2
    agg = info["aggregated"]
    for key in ("gsr", "dr", "msr", "mean_jerk_m_s3", "time_per_object_s", "per_round_spread"):
        assert key in agg, key
    for row in info["per_round"]:
        assert 0 < row["msr"] <= row["motion_s"] / row["total_s"] + 1e-9
        assert row["total_s"] <= 30.0 * row["objects"] + 20.0  # the 30 s-per-object limit
        assert row["replay"].endswith(f"round_{row['index']:03d}.rrd")
    assert eval_cli.EvalConfig().rounds == 15


def test_the_replay_holds_depth_scene_plan_path_gripper_and_scalars(oracle_eval):
    import rerun as rr

    info = json.loads((oracle_eval / "eval_info.json").read_text())
    path = info["per_round"][0]["replay"]
    rec = rr.dataframe.load_recording(path)
    entities = {c.entity_path for c in rec.schema().component_columns()}
    for e in (
        "/camera/depth",
        "/world/table",
        "/world/box",
        "/world/plan",
        "/world/hand",
        "/gripper/closure",
        "/metrics/reward",
        "/metrics/running_gsr",
    ):
        assert e in entities, e
    assert any(e.startswith("/world/objects/") for e in entities)
    depth = rec.view(index="interaction", contents="/camera/depth").select().read_all()
    assert depth.num_rows == info["per_round"][0]["interactions"]
    gsr = rec.view(index="interaction", contents="/metrics/running_gsr").select().read_all()
    col = [c for c in gsr.column_names if "scalars" in c.lower()][0]
    last = np.asarray(gsr.column(col).to_pylist()[-1]).reshape(-1)[0]
    row = info["per_round"][0]
    assert last == pytest.approx(row["successes"] / row["attempts"])


def test_replay_command_reproduces_a_round_and_a_dataset_episode(
    oracle_eval, reference, tmp_path, capsys
):
    out = tmp_path / "r.rrd"
    assert replay_cli.main([f"--eval_dir={oracle_eval}", "--round=1", f"--output={out}"]) == 0
    assert out.stat().st_size > 1000 and "differs" not in capsys.readouterr().out
    assert replay_cli.main([f"--eval_dir={oracle_eval}", "--round=1", f"--output={out}"]) == 2
    ep = tmp_path / "ep.rrd"
    assert replay_cli.main([f"--dataset.root={reference}", "--episode=1", f"--output={ep}"]) == 0
    import rerun as rr

    view = rr.dataframe.load_recording(str(ep)).view(index="frame", contents="/world/plan")
    assert view.select().read_all().num_rows > 10
    assert (
        replay_cli.main(
            [f"--dataset.root={reference}", "--episode=99", f"--output={tmp_path / 'x.rrd'}"]
        )
        == 2
    )


def test_random_intervals_observe_wherever_the_arm_is(tmp_path):
    out = tmp_path / "ri"
    args = [
        "--rounds=1",
        *SMALL,
        "--interval.kind=random",
        "--interval.max=8",
        f"--output_dir={out}",
    ]
    assert eval_cli.main(args) == 0
    row = json.loads((out / "eval_info.json").read_text())["per_round"][0]
    # 2 x 16 waypoints cut every 1..8 waypoints: at least 4 observations (unless cleared)
    assert row["interactions"] >= 4 or row["removed"] == row["objects"]


def test_compare_writes_table_json_and_chart(oracle_eval, tmp_path, capsys):
    out = tmp_path / "cmp"
    args = [f"--eval_dirs=[{oracle_eval},{oracle_eval}]", f"--output_dir={out}"]
    assert compare_cli.main(args) == 0
    text = capsys.readouterr().out
    assert "GSR" in text and "±" in text
    rows = json.loads((out / "comparison.json").read_text())["rows"]
    info = json.loads((oracle_eval / "eval_info.json").read_text())
    assert rows[0]["gsr"] == pytest.approx(info["aggregated"]["gsr"])
    per = [r["dr"] for r in info["per_round"]]
    assert rows[0]["dr_round_std"] == pytest.approx(float(np.std(per)))
    assert (out / "comparison.png").stat().st_size > 5000
    assert compare_cli.main([f"--eval_dirs=[{tmp_path}]", f"--output_dir={tmp_path / 'c2'}"]) == 2
    # never overwrites
    assert compare_cli.main([f"--eval_dirs=[{oracle_eval}]", f"--output_dir={out}"]) == 2
    # labels name the rows, one per folder
    args = [f"--eval_dirs=[{oracle_eval}]", "--labels=[ceiling]", f"--output_dir={tmp_path / 'c3'}"]
    assert compare_cli.main(args) == 0
    assert (
        json.loads((tmp_path / "c3" / "comparison.json").read_text())["rows"][0]["name"]
        == "ceiling"
    )
    args = [f"--eval_dirs=[{oracle_eval}]", "--labels=[a,b]", f"--output_dir={tmp_path / 'c4'}"]
    assert compare_cli.main(args) == 2 and not (tmp_path / "c4").exists()


def test_an_object_glob_that_matches_nothing_is_one_line(tmp_path, capsys):
    args = ["--rounds=1", "--scene.objects=no_such_object_*", f"--output_dir={tmp_path / 'g'}"]
    assert eval_cli.main(args) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "no_such_object" in err[0]
    assert not (tmp_path / "g").exists()


def _rounds(out):
    rows = json.loads((out / "eval_info.json").read_text())["per_round"]
    return [{k: v for k, v in r.items() if k not in ("wall_s", "replay")} for r in rows]


@pytest.mark.integration  # forks worker processes
@pytest.mark.parametrize("policy", ["oracle", "pretrained"])
def test_parallel_rounds_give_the_same_metrics(tmp_path, policy):
    from pathlib import Path

    flags = ["--rounds=3", *SMALL]
    if policy == "pretrained":  # the shipped learned policy: candidates and CEM in torch
        shipped = Path(__file__).parents[1] / "results" / "pretrained" / "mars_td3bc"
        flags += [f"--policy.path={shipped}", "--policy.candidates=16", "--policy.refine_iters=1"]
    runs = {}
    for workers in (1, 2):
        out = tmp_path / f"w{workers}"
        extra = ["--rerun=true"] if workers == 2 else []
        assert eval_cli.main([*flags, f"--workers={workers}", f"--output_dir={out}", *extra]) == 0
        runs[workers] = _rounds(out)
    assert [r["index"] for r in runs[2]] == [0, 1, 2]
    assert runs[1] == runs[2]
    assert sum(r["attempts"] for r in runs[1]) > 0
    assert sorted(p.name for p in (tmp_path / "w2" / "replays").iterdir()) == [
        f"round_{i:03d}.rrd" for i in range(3)
    ]


def test_zero_workers_is_one_line(tmp_path, capsys):
    out = tmp_path / "none"
    assert eval_cli.main(["--rounds=1", "--workers=0", f"--output_dir={out}"]) != 0
    assert "workers must be >= 1" in capsys.readouterr().err
    assert not out.exists()
