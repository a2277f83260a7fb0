"""Hard edges of the cell's command lines: bad flags and bad object files end in one line on
stderr naming the flag or file, a non-zero exit, and no output folder (nothing overwritten).

Every case fails in validation, before a physics world or a folder exists, so these are fast."""

from __future__ import annotations

import json
from collections.abc import Iterator
from pathlib import Path

import pytest

from grasp_mars.cli import compare as compare_cli
from grasp_mars.cli import eval as eval_cli
from grasp_mars.cli import generate as generate_cli
from grasp_mars.constants import OBJECTS_PER_ROUND
from grasp_mars.geometry import CameraConfig
from grasp_mars.sim.scene import SceneConfig, load_object_set

PRIMITIVES = Path(__file__).resolve().parents[1] / "sim_assets" / "primitives"
SMALL = ["--rounds=1", "--interactions=1", "--scene.num_objects=1", "--scene.layout=packed"]


def assert_one_line_error(rc: int, capsys, out: Path, *needles: str) -> str:
    """Non-zero exit, exactly one stderr line that contains every needle, no output folder."""
    err = capsys.readouterr().err.strip().splitlines()
    assert rc != 0
    assert len(err) == 1, err
    for needle in needles:
        assert needle in err[0], err[0]
    assert not out.exists()
    return err[0]


def run_both(tmp_path: Path, flags: list[str]) -> Iterator[tuple[int, Path]]:
    """Run eval, then generate, with the same flags: (exit code, output folder) of each, the
    next run starting only after the caller has read the previous one's stderr."""
    for name, cli in (("ev", eval_cli), ("gen", generate_cli)):
        out = tmp_path / name
        yield cli.main([*SMALL, *flags, f"--output_dir={out}"]), out


@pytest.fixture
def bad_urdf_dir(tmp_path: Path) -> Path:
    """A folder of a good cube and a truncated URDF."""
    d = tmp_path / "objs_bad"
    d.mkdir()
    (d / "box_01.urdf").write_text((PRIMITIVES / "box_01.urdf").read_text())
    (d / "box_01.obj").write_text((PRIMITIVES / "box_01.obj").read_text())
    (d / "bad.urdf").write_text("<robot><link")
    return d


@pytest.fixture
def missing_mesh_dir(tmp_path: Path) -> Path:
    """A folder with one URDF whose mesh file is not there."""
    d = tmp_path / "objs_nomesh"
    d.mkdir()
    text = (PRIMITIVES / "box_01.urdf").read_text().replace("box_01.obj", "missing.obj")
    (d / "cube.urdf").write_text(text)
    return d


# ---- eval only --------------------------------------------------------------------------


@pytest.mark.parametrize("value", ["0", "-3"])
def test_eval_refuses_no_interactions(tmp_path, capsys, value):
    out = tmp_path / "ev"
    rc = eval_cli.main(
        ["--rounds=1", "--scene.num_objects=1", f"--interactions={value}", f"--output_dir={out}"]
    )
    assert_one_line_error(rc, capsys, out, "interactions")


def test_eval_refuses_a_bad_interval_before_the_folder(tmp_path, capsys):
    """interval.validate used to run after the output folder was made."""
    out = tmp_path / "ev"
    rc = eval_cli.main([*SMALL, "--interval.max=99", f"--output_dir={out}"])
    assert_one_line_error(rc, capsys, out, "interval.max")


# ---- eval and generate --------------------------------------------------------------------


@pytest.mark.parametrize(
    "flag, needle",
    [
        (f"--scene.num_objects={OBJECTS_PER_ROUND + 1}", "scene.num_objects"),
        ("--scene.num_objects=100", "scene.num_objects"),
        ("--scene.num_objects=0", "scene.num_objects"),
        ("--scene.object_scale=0", "scene.object_scale"),
        ("--scene.object_scale=-0.5", "scene.object_scale"),
        ("--scene.object_scale=nan", "scene.object_scale"),
        ("--camera.width=0", "camera.width"),
        ("--camera.height=-1", "camera.height"),
        ("--camera.fov_deg=0", "camera.fov_deg"),
        ("--camera.fov_deg=180", "camera.fov_deg"),
        ("--camera.fov_deg=720", "camera.fov_deg"),
        ("--camera.near_m=0", "camera.near_m"),
        ("--camera.far_m=0.05", "camera.far_m"),
        ("--camera.radius_m=0", "camera.radius_m"),
        ("--camera.polar_rad=0", "camera.polar_rad"),
        ("--scene.objects=/nonexistent/folder", "/nonexistent/folder"),
        ("--scene.objects=/nonexistent/*.urdf", "matches no URDF"),
    ],
)
def test_bad_scene_and_camera_flags(tmp_path, capsys, flag, needle):
    # SMALL sets num_objects=1; a later flag of the same name wins in draccus
    for rc, out in run_both(tmp_path, [flag]):
        assert_one_line_error(rc, capsys, out, needle)


def test_malformed_urdf_is_named(tmp_path, capsys, bad_urdf_dir):
    for rc, out in run_both(tmp_path, [f"--scene.objects={bad_urdf_dir}"]):
        line = assert_one_line_error(rc, capsys, out, "scene.objects", "bad.urdf")
        assert "not valid XML" in line


def test_missing_mesh_is_named(tmp_path, capsys, missing_mesh_dir):
    for rc, out in run_both(tmp_path, [f"--scene.objects={missing_mesh_dir}"]):
        assert_one_line_error(rc, capsys, out, "cube.urdf", "missing.obj")


def test_generate_resume_with_a_bad_flag_touches_nothing(tmp_path, capsys):
    """Validation comes before the resume logic, which could drop unfinished rounds."""
    out = tmp_path / "gen"
    (out / "rounds").mkdir(parents=True)
    sentinel = out / "rounds" / "round_000000.partial"
    sentinel.write_text("keep me")
    rc = generate_cli.main([*SMALL, "--camera.width=0", "--resume=true", f"--output_dir={out}"])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc != 0 and len(err) == 1 and "camera.width" in err[0]
    assert sorted(p.name for p in out.rglob("*")) == ["round_000000.partial", "rounds"]
    assert sentinel.read_text() == "keep me"


# ---- the library checks behind them ------------------------------------------------------


def test_defaults_and_shipped_object_sets_are_valid():
    SceneConfig().validate()
    SceneConfig(num_objects=OBJECTS_PER_ROUND, object_scale=0.5).validate()
    CameraConfig().validate()
    CameraConfig(width=128, height=96, fov_deg=60.0).validate()
    assert len(load_object_set("train")) > 0 and len(load_object_set("test")) > 0
    assert len(load_object_set(str(PRIMITIVES))) == 80  # 8 families of 10


@pytest.mark.parametrize(
    "name, text, needle",
    [
        ("notxml.urdf", "this is not xml", "not valid XML"),
        ("empty.urdf", "", "not valid XML"),
        ("root.urdf", '<foo><link name="a"/></foo>', "expected <robot>"),
        ("nolink.urdf", '<robot name="r"></robot>', "no <link>"),
        (
            "ply.urdf",
            '<robot name="r"><link name="a"><visual><geometry><mesh filename="a.ply"/>'
            "</geometry></visual></link></robot>",
            "a.ply",
        ),
    ],
)
def test_validate_urdf_names_file_and_reason(tmp_path, name, text, needle):
    (tmp_path / name).write_text(text)
    with pytest.raises(ValueError) as exc:
        load_object_set(str(tmp_path))
    msg = str(exc.value)
    assert name in msg and needle in msg and "\n" not in msg


def test_package_prefixed_and_parent_folder_meshes_are_found(tmp_path):
    """PyBullet resolves package:// and meshes in a parent folder; so does the check."""
    (tmp_path / "meshes").mkdir()
    (tmp_path / "meshes" / "c.obj").write_text((PRIMITIVES / "box_01.obj").read_text())
    urdfs = tmp_path / "urdf"
    urdfs.mkdir()
    text = (PRIMITIVES / "box_01.urdf").read_text()
    (urdfs / "a.urdf").write_text(text.replace("box_01.obj", "package://meshes/c.obj"))
    (urdfs / "b.urdf").write_text(text.replace("box_01.obj", "meshes/c.obj"))
    assert [o.name for o in load_object_set(str(urdfs))] == ["a", "b"]


# ---- compare ----------------------------------------------------------------------------


def _eval_info(**over) -> dict:
    per = [{"gsr": 1.0, "dr": 1.0, "msr": 0.5}]
    info = {
        "per_round": per,
        "aggregated": {"gsr": 1.0, "dr": 1.0, "msr": 0.5, "mean_jerk_m_s3": 3.0},
        "config": {"policy": {"type": "oracle", "path": None}},
    }
    return info | over


def _eval_dir(tmp_path: Path, name: str, content: str) -> Path:
    d = tmp_path / name
    d.mkdir()
    (d / "eval_info.json").write_text(content)
    return d


@pytest.mark.parametrize(
    "content, needles",
    [
        ("{not json", ["not valid JSON"]),
        ("", ["not valid JSON"]),
        (json.dumps({k: v for k, v in _eval_info().items() if k != "aggregated"}), ["aggregated"]),
        (json.dumps(_eval_info(aggregated={"dr": 1.0, "msr": 0.5})), ["aggregated.gsr"]),
        (json.dumps(_eval_info(aggregated={"gsr": "high", "dr": 1, "msr": 0})), ["aggregated.gsr"]),
        (json.dumps(_eval_info(per_round=[{"dr": 1.0, "msr": 0.5}])), ["per_round[0].gsr"]),
        (json.dumps(_eval_info(config={})), ["config.policy"]),
        (json.dumps([1, 2]), ["config"]),
        (
            json.dumps(_eval_info(aggregated={"gsr": float("nan"), "dr": 1, "msr": 0})),
            ["aggregated.gsr", "nan"],
        ),
        (
            json.dumps(_eval_info(aggregated={"gsr": 7.5, "dr": 1, "msr": 0})),
            ["aggregated.gsr", "[0, 1]"],
        ),
        (json.dumps(_eval_info(per_round=[])), ["per_round is empty"]),
    ],
)
def test_compare_names_file_and_key(tmp_path, capsys, content, needles):
    bad = _eval_dir(tmp_path, "bad", content)
    out = tmp_path / "cmp"
    rc = compare_cli.main([f"--eval_dirs=[{bad}]", f"--output_dir={out}"])
    assert_one_line_error(rc, capsys, out, str(bad / "eval_info.json"), *needles)


def test_compare_accepts_a_minimal_valid_file(tmp_path, capsys):
    good = _eval_dir(tmp_path, "good", json.dumps(_eval_info()))
    out = tmp_path / "cmp"
    assert compare_cli.main([f"--eval_dirs=[{good}]", f"--output_dir={out}"]) == 0
    rows = json.loads((out / "comparison.json").read_text())["rows"]
    assert rows[0]["name"] == "oracle" and rows[0]["gsr"] == 1.0
    assert rows[0]["mean_jerk_m_s3"] == 3.0 and rows[0]["time_per_object_s"] is None


# ---- executor flags, config files, disk ----------------------------------------------------


@pytest.mark.parametrize(
    "flag, needle",
    [
        ("--executor.record_hz=0", "executor.record_hz"),
        ("--scene.physics_hz=10", "scene.physics_hz"),
        ("--executor.limits.max_velocity_rad_s=0", "executor.limits.max_velocity_rad_s"),
        ("--executor.gripper.open_s=-0.5", "executor.gripper.open_s"),
        ("--executor.hold_s_per_waypoint=-1", "executor.hold_s_per_waypoint"),
        ("--executor.gripper.close_s=nan", "executor.gripper.close_s"),
    ],
)
def test_an_executor_setting_no_sequence_runs_with_is_one_line(tmp_path, capsys, flag, needle):
    """Settings that used to divide by zero, crash ruckig or silently record 0 attempts."""
    for rc, out in run_both(tmp_path, [flag]):
        assert_one_line_error(rc, capsys, out, needle)


def test_a_malformed_config_file_names_the_file_line_and_reason(tmp_path, capsys):
    bad = tmp_path / "bad.yaml"
    bad.write_text("rounds: [1\n")
    out = tmp_path / "ev"
    rc = eval_cli.main([f"--config_path={bad}", f"--output_dir={out}"])
    assert_one_line_error(rc, capsys, out, str(bad), "line 2", "expected ',' or ']'")


def test_a_run_bigger_than_the_disk_is_refused_before_any_folder(tmp_path, capsys):
    """--rounds=1000000000 no longer builds its index list after making the folder."""
    out = tmp_path / "gen"
    rc = generate_cli.main([*SMALL[1:], "--rounds=1000000000", f"--output_dir={out}"])
    assert_one_line_error(rc, capsys, out, "1000000000 rounds need at least", "GB free")


def test_an_output_folder_that_cannot_be_made_is_one_line(tmp_path, capsys):
    """An OSError making the output folder (a read-only disk, no permission; here a parent
    that is a file, which root cannot write through either) is one line, for eval and
    generate, not a traceback."""
    parent = tmp_path / "a_file"
    parent.write_text("")
    for cli in (eval_cli, generate_cli):
        rc = cli.main([*SMALL, f"--output_dir={parent}/x"])
        err = capsys.readouterr().err.strip().splitlines()
        assert rc == 2 and len(err) == 1 and "Not a directory" in err[0], err


def test_write_json_is_atomic(tmp_path, monkeypatch):
    """A write that fails half-way (a full disk) leaves the old file, not a truncated one."""
    from grasp_mars import io

    path = tmp_path / "eval_info.json"
    io.write_json(path, {"a": 1})

    def full_disk(self, text, *a, **k):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(Path, "write_text", full_disk)
    with pytest.raises(OSError, match="No space left"):
        io.write_json(path, {"a": 2})
    monkeypatch.undo()
    assert json.loads(path.read_text()) == {"a": 1}
    assert [p.name for p in tmp_path.iterdir()] == ["eval_info.json"]
