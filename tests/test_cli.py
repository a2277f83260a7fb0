import json
import re

import pytest

from grasp_mars.cli import analyze_mars as analyze_cli
from grasp_mars.cli import compare as compare_cli
from grasp_mars.cli import demo as demo_cli
from grasp_mars.cli import encode as encode_cli
from grasp_mars.cli import eval as eval_cli
from grasp_mars.cli import export_lerobot as export_cli
from grasp_mars.cli import generate as generate_cli
from grasp_mars.cli import probe_encoder as probe_cli
from grasp_mars.cli import replay as replay_cli
from grasp_mars.cli import reproduce as reproduce_cli
from grasp_mars.cli import train as train_model_cli
from grasp_mars.cli import train_encoder as train_cli

ONE_CUBE = [
    "--scene.layout=packed",
    "--scene.objects=sim_assets/primitives/box_01.urdf",
    "--scene.num_objects=1",
    "--rounds=1",
    "--interactions=1",
]


def option_help(text: str) -> dict[str, str]:
    """Map each ``--section.field`` option of an argparse help page to its help text."""
    body = text.split("options:", 1)[1]
    out, current = {}, None
    for line in body.splitlines():
        m = re.match(r"^\s{2}(--[\w.]+)(?: \[?\w+\]?)?\s*(.*)$", line)
        if m:
            current = m.group(1)
            out[current] = m.group(2)
        elif current and line.startswith(" " * 10):
            out[current] += " " + line.strip()
        elif not line.strip() or not line.startswith(" "):
            current = None
    return out


HELP_CASES = [
    (m, [])
    for m in (
        eval_cli,
        demo_cli,
        reproduce_cli,
        generate_cli,
        train_cli,
        encode_cli,
        export_cli,
        probe_cli,
        analyze_cli,
        replay_cli,
        compare_cli,
    )
] + [
    (train_model_cli, [f"--policy.type={kind}"])
    for kind in ("mars", "td3bc", "dense_td3bc", "frameskip_td3bc", "multistep_td3bc", "mars_td3bc")
]


@pytest.mark.parametrize("module,flags", HELP_CASES)
def test_help_explains_every_field(module, flags, capsys):
    """--help gives a description and a default for every field flag."""
    assert module.main([*flags, "--help"]) == 0
    helps = option_help(capsys.readouterr().out)
    fields = {k: v for k, v in helps.items() if k != "--config_path" and "Config file" not in v}
    assert fields, "no field flags found"
    missing = [k for k, v in fields.items() if "(default" not in v or len(v.split()) < 3]
    assert not missing, f"flags without help: {missing}"


def test_eval_writes_results_and_refuses_to_overwrite(tmp_path, capsys):
    out = tmp_path / "ev"
    assert eval_cli.main([*ONE_CUBE, f"--output_dir={out}"]) == 0
    info = json.loads((out / "eval_info.json").read_text())
    agg = info["aggregated"]
    assert set(agg) >= {"gsr", "dr", "msr", "attempts", "successes", "eval_s"}
    assert agg["attempts"] == 1 and agg["successes"] == 1 and agg["gsr"] == 1.0
    assert info["per_round"][0]["removed"] == 1
    assert 0.0 < agg["msr"] < 1.0
    assert info["config"]["scene"]["layout"] == "packed"
    before = (out / "eval_info.json").read_bytes()
    capsys.readouterr()
    assert eval_cli.main([*ONE_CUBE, f"--output_dir={out}"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "already exists" in err[0]
    assert (out / "eval_info.json").read_bytes() == before


@pytest.mark.parametrize(
    "flags, message",
    [
        (["--policy.type=nope"], "policy.type"),
        (["--rounds=x"], "rounds"),
        (["--scene.layout=heap"], "layout"),
        (["--scene.objects=/nonexistent/*.urdf"], "matches no URDF"),
    ],
)
def test_bad_flags_give_one_line_errors(tmp_path, capsys, flags, message):
    rc = eval_cli.main([*flags, f"--output_dir={tmp_path / 'x'}"])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2
    assert len(err) == 1 and message in err[0]
    assert not (tmp_path / "x").exists()
