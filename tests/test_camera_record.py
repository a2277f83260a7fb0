"""The camera is recorded, not assumed: the dataset's generate_config.json, the encoder trained
on it (config.json, bundled with every learned policy), the policy's heightmap; an evaluation
with another camera than the policy's training data is refused, a scripted rule adapts."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest

from grasp_mars.cli import eval as eval_cli
from grasp_mars.cli import train_encoder as train_cli
from grasp_mars.data.loading import dataset_camera
from grasp_mars.geometry import CameraConfig, camera_from_dict
from grasp_mars.perception.encoder import DepthEncoder
from grasp_mars.policies.factory import PolicySpec, make_policy
from grasp_mars.rollout.loop import fit_camera

SHIPPED = Path(__file__).parents[1] / "results" / "pretrained" / "mars_td3bc"
TILTED = {"polar_rad": 0.5, "radius_m": 0.45}


def test_a_dataset_names_its_camera(reference, tmp_path):
    recorded = json.loads((reference / "generate_config.json").read_text())["config"]["camera"]
    assert recorded["polar_rad"] == CameraConfig().polar_rad
    assert dataset_camera(reference) == CameraConfig()  # recorded, the default one
    copy = tmp_path / "d"
    copy.mkdir()
    (copy / "generate_config.json").write_text(json.dumps({"config": {"camera": TILTED}}))
    assert dataset_camera(copy) == CameraConfig(**TILTED)
    assert dataset_camera(tmp_path / "none") == CameraConfig()  # older data: the default
    with pytest.raises(ValueError, match="is not a camera config"):
        camera_from_dict({"polar": 0.5}, "x.json")
    with pytest.raises(ValueError, match="fov_deg"):
        camera_from_dict({"fov_deg": 0.0}, "x.json")


def test_the_encoder_records_the_camera_of_its_training_data(reference, tmp_path):
    data = tmp_path / "tilted"
    shutil.copytree(reference, data)
    gen = json.loads((data / "generate_config.json").read_text())
    gen["config"]["camera"] |= TILTED
    (data / "generate_config.json").write_text(json.dumps(gen))
    out = tmp_path / "enc"
    flags = [f"--dataset.root={data}", f"--output_dir={out}", "--steps=2", "--batch_size=8"]
    assert train_cli.main(flags) == 0
    assert json.loads((out / "config.json").read_text())["camera"]["polar_rad"] == 0.5
    enc = DepthEncoder.from_pretrained(out)
    assert enc.camera == CameraConfig(**gen["config"]["camera"])
    with pytest.raises(ValueError, match="the encoder expects 64x64"):
        enc.set_camera(CameraConfig(width=32, height=32))


def test_a_learned_policy_refuses_another_camera_and_its_heightmap_is_its_own():
    policy = make_policy(PolicySpec(path=str(SHIPPED)))
    camera = policy.model.encoder.camera
    assert camera == CameraConfig()  # the shipped encoder records none: the default one
    assert policy.model.heightmap.camera == camera
    fit_camera(policy, CameraConfig())
    with pytest.raises(ValueError, match=r"polar_rad 0.5 \(trained with"):
        fit_camera(policy, CameraConfig(**TILTED))


def test_an_evaluation_with_another_camera_is_one_line_and_leaves_nothing(tmp_path, capsys):
    out = tmp_path / "e"
    flags = [f"--policy.path={SHIPPED}", "--rounds=1", f"--output_dir={out}"]
    assert eval_cli.main([*flags, "--camera.polar_rad=0.5", "--camera.radius_m=0.45"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "differs from the one this policy was trained with" in err[0]
    assert "radius_m 0.45" in err[0] and not out.exists()


def test_the_heightmap_rule_reads_the_camera_it_is_given():
    policy = make_policy(PolicySpec(type="heightmap_oracle"))
    assert policy.hm.camera == CameraConfig()
    fit_camera(policy, CameraConfig(**TILTED))
    assert policy.hm.camera == CameraConfig(**TILTED)


def test_a_lerobot_policy_refuses_another_camera_than_its_exports(tmp_path):
    """lerobot-train's train_config.json names the exported dataset, whose export record
    names the camera; a folder that records neither is not checked."""
    from types import SimpleNamespace

    from grasp_mars.data.lerobot_format import EXPORT_FILE
    from grasp_mars.policies.lerobot_chunk import LerobotChunkPolicy

    export, folder = tmp_path / "export", tmp_path / "pretrained_model"
    export.mkdir()
    folder.mkdir()
    tilted = CameraConfig(**TILTED)
    stats = {"camera": {k: getattr(tilted, k) for k in vars(tilted)}, "source": "gone"}
    (export / EXPORT_FILE).write_text(json.dumps({"stats": stats}))
    (folder / "train_config.json").write_text(json.dumps({"dataset": {"root": str(export)}}))
    fake = SimpleNamespace(path=folder)
    fake.trained_camera = lambda: LerobotChunkPolicy.trained_camera(fake)
    assert fake.trained_camera() == tilted
    LerobotChunkPolicy.use_camera(fake, tilted)
    with pytest.raises(ValueError, match=r"polar_rad 1.047.* \(trained with 0.5\)"):
        LerobotChunkPolicy.use_camera(fake, CameraConfig())
    (folder / "train_config.json").unlink()
    assert fake.trained_camera() is None
    LerobotChunkPolicy.use_camera(fake, CameraConfig())  # nothing recorded: nothing to refuse
