"""lerobot's own ACT on our data: the export, lerobot-train on it, and its folder evaluated in
our cell through grasp-mars-eval."""

from __future__ import annotations

import json
import shlex
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from conftest import SMALL

from grasp_mars.apps.export_lerobot import interactions
from grasp_mars.cli import eval as eval_cli
from grasp_mars.cli import export_lerobot as export_cli
from grasp_mars.constants import HORIZON
from grasp_mars.data import features as F
from grasp_mars.data.lerobot_format import (
    DEPTH_IMAGE,
    DEPTH_IMAGE_RANGE_M,
    IMAGE_STATE,
    depth_image,
)
from grasp_mars.data.loading import read_columns


@pytest.fixture(scope="module")
def exported(reference, tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("export") / "ref_lerobot"
    assert export_cli.main([f"--dataset.root={reference}", f"--output_dir={out}"]) == 0
    return out


def load(root: Path, **kw):
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    return LeRobotDataset(f"grasp_mars/{root.name}", root=root, **kw)


def test_depth_image_maps_the_range_to_0_255():
    lo, hi = DEPTH_IMAGE_RANGE_M
    img = depth_image(np.array([[lo - 0.1, lo, lo + (hi - lo) / 4, hi, 2.0]], dtype=np.float32))
    assert img.shape == (1, 5, 3) and img.dtype == np.uint8
    assert img[0, :, 0].tolist() == [0, 0, 64, 255, 255]
    assert (img[..., 0] == img[..., 2]).all()


def test_one_episode_per_interaction_with_its_fresh_image(reference, exported):
    src = read_columns(
        reference,
        [
            "episode_index",
            F.INTERACTION_INDEX,
            F.DEPTH,
            F.EE_POS,
            F.STATE,
            F.GRIPPER,
            F.ACTION,
            F.FRESH,
        ],
    )
    groups = interactions(src)
    ds = load(exported)
    assert ds.num_episodes == len(groups) and ds.num_frames == len(src[F.ACTION])
    assert DEPTH_IMAGE in ds.meta.camera_keys
    assert F.OBJECTS not in ds.meta.features  # never the privileged state
    for e in (0, len(groups) - 1):
        g = groups[e]
        assert src[F.FRESH][g[0]].all() and not src[F.FRESH][g[1:]].any()
        want = depth_image(src[F.DEPTH][g[0]])[..., 0] / 255.0
        for k in (0, len(g) - 1):  # every frame carries the interaction's fresh view
            item = ds[int(ds.meta.episodes[e]["dataset_from_index"]) + k]
            np.testing.assert_allclose(item[DEPTH_IMAGE][0].numpy(), want, atol=1e-6)
            state = np.r_[src[F.EE_POS][g[k]], src[F.STATE][g[k], 3], src[F.GRIPPER][g[k]]]
            np.testing.assert_allclose(item[IMAGE_STATE].numpy(), state, rtol=1e-6)
            np.testing.assert_allclose(item[F.ACTION].numpy(), src[F.ACTION][g[k]], rtol=1e-6)


def test_a_chunk_from_the_fresh_frame_is_the_emitted_sequence(reference, exported):
    """16 actions ahead of an interaction's first frame are that interaction's sequence; a chunk
    from a later frame is padded at the interaction's end, never the next sequence."""
    ds = load(exported, delta_timestamps={F.ACTION: [k / F.FPS for k in range(HORIZON)]})
    src = read_columns(reference, ["episode_index", F.INTERACTION_INDEX, F.ACTION])
    g = interactions(src)[1]
    start = int(ds.meta.episodes[1]["dataset_from_index"])
    first = ds[start]
    np.testing.assert_allclose(first[F.ACTION].numpy(), src[F.ACTION][g], rtol=1e-6)
    assert not first["action_is_pad"].any()
    later = ds[start + 5]
    assert later["action_is_pad"].tolist() == [False] * (len(g) - 5) + [True] * 5


def test_successes_only_keeps_the_interactions_that_grasped(tmp_path):
    """Filtered BC's data: a half-uniform random policy misses two of its four grasps here."""
    from conftest import run_generate

    src_dir, out = tmp_path / "mixed", tmp_path / "succ"
    mixed = ["--rounds=2", "--seed=0", "--policy.random.pick=mix"]
    assert run_generate(src_dir, *mixed, "--policy.random.uniform_fraction=0.5") == 0
    flags = [f"--dataset.root={src_dir}", f"--output_dir={out}", "--episodes=successes"]
    assert export_cli.main(flags) == 0
    src = read_columns(src_dir, ["episode_index", F.INTERACTION_INDEX, F.SUCCESS])
    grasped = [g for g in interactions(src) if src[F.SUCCESS][g].any()]
    assert 0 < len(grasped) < len(interactions(src))
    ds = load(out)
    assert ds.num_episodes == len(grasped)
    assert ds.num_frames == sum(len(g) for g in grasped)
    stats = json.loads((out / "grasp_mars_export.json").read_text())["stats"]
    assert stats["selection"] == "successes" and stats["episodes"] == len(grasped)
    assert stats["camera"]["polar_rad"] == pytest.approx(1.0471975511965976)  # recorded


def test_export_refuses_an_existing_folder_and_bad_flags(reference, exported, capsys):
    before = sorted(p.name for p in exported.iterdir())
    assert export_cli.main([f"--dataset.root={reference}", f"--output_dir={exported}"]) == 2
    assert "already exists" in capsys.readouterr().err
    assert sorted(p.name for p in exported.iterdir()) == before
    out = exported.parent / "never"
    assert export_cli.main([f"--dataset.root={reference}", f"--output_dir={out}",
                            "--episodes=some"]) == 2  # fmt: skip
    assert "episodes must be one of all, successes" in capsys.readouterr().err
    assert not out.exists()


TINY_ACT = [
    "--policy.type=act",
    "--policy.device=cpu",
    "--policy.push_to_hub=false",
    "--policy.pretrained_backbone_weights=null",  # nothing is downloaded
    "--policy.chunk_size=16",
    "--policy.n_action_steps=16",
    "--policy.dim_model=32",
    "--policy.dim_feedforward=64",
    "--policy.n_heads=2",
    "--policy.n_encoder_layers=1",
    "--policy.n_vae_encoder_layers=1",
    "--policy.latent_dim=4",
]


@pytest.mark.integration  # lerobot-train in a subprocess
def test_lerobot_trains_act_on_the_export_and_our_evaluator_runs_it(exported, tmp_path):
    """lerobot-train (lerobot's own entry point) for a few steps, then one evaluation round:
    the chunk is executed as one 16-waypoint sequence per observation."""
    run = tmp_path / "act"
    train = Path(sys.executable).with_name("lerobot-train")
    cmd = [
        str(train),
        f"--dataset.repo_id=grasp_mars/{exported.name}",
        f"--dataset.root={exported}",
        *TINY_ACT,
        f"--output_dir={run}",
        "--steps=3",
        "--batch_size=4",
        "--num_workers=0",
        "--save_freq=3",
        "--log_freq=1",
        "--wandb.enable=false",
    ]
    subprocess.run(cmd, check=True, capture_output=True)
    folder = run / "checkpoints" / "last" / "pretrained_model"
    assert json.loads((folder / "config.json").read_text())["type"] == "act"
    out = tmp_path / "eval"
    flags = ["--rounds=1", *SMALL[:2], f"--policy.path={folder}", f"--output_dir={out}"]
    assert eval_cli.main(flags) == 0
    info = json.loads((out / "eval_info.json").read_text())
    (row,) = info["per_round"]
    assert row["interactions"] == 2 and info["aggregated"]["attempts"] >= 0
    assert 0.0 < info["aggregated"]["msr"] <= 1.0
    assert info["policy"] == {"type": "act", "path": str(folder)}  # what was evaluated
    assert info["config"]["policy"]["type"] == "act"
    # (lerobot-eval of an ACT folder: test_lerobot_train's test of lerobot's three tools)
    _a_crafted_processor_step_is_refused(folder, tmp_path)


def _a_crafted_processor_step_is_refused(folder: Path, tmp_path: Path) -> None:
    """A pretrained_model whose policy_preprocessor.json names a class that is not one of
    lerobot's registered steps (here subprocess.Popen, which lerobot would import and call) is
    refused in one line before anything of it runs: no command ran, no output folder."""
    import shutil

    crafted = tmp_path / "crafted"
    shutil.copytree(folder, crafted)
    pre = crafted / "policy_preprocessor.json"
    spec = json.loads(pre.read_text())
    marker = tmp_path / "ran"
    spec["steps"].insert(
        0, {"class": "subprocess.Popen", "config": {"args": ["touch", str(marker)]}}
    )
    pre.write_text(json.dumps(spec))
    out = tmp_path / "eval_crafted"
    proc = subprocess.run(
        [sys.executable, "-m", "grasp_mars.cli.eval", f"--policy.path={crafted}",
         f"--output_dir={out}", "--rounds=1"],
        capture_output=True, text=True,
    )  # fmt: skip
    assert proc.returncode == 2, proc.stderr
    assert "subprocess.Popen" in proc.stderr and "registered processor steps" in proc.stderr
    assert "Traceback" not in proc.stderr
    assert not marker.exists() and not out.exists()


def test_a_lerobot_folder_takes_no_mars_flags(exported, tmp_path, capsys):
    folder = tmp_path / "fake"
    folder.mkdir()
    (folder / "config.json").write_text(json.dumps({"type": "act"}))
    out = tmp_path / "ev"
    assert eval_cli.main(
        [f"--policy.path={folder}", "--policy.candidates=4", f"--output_dir={out}"]
    )
    assert "applies to grasp_mars sequence-policy folders" in capsys.readouterr().err
    assert not out.exists()


@pytest.mark.integration  # lerobot-train in a subprocess
def test_the_reproduce_stage_trains_once_records_and_evaluates_diffusion(
    reference, exported, tmp_path, capsys
):
    """grasp-mars-reproduce's lerobot stages: the export and lerobot-train at the report's
    Diffusion Policy size (2 steps), recorded so the report can quote the command; a finished
    folder is reused, an interrupted one trained again; the folder evaluates for one round."""
    from grasp_mars.experiments import lerobot_stages as ls
    from grasp_mars.experiments.commands import command_of
    from grasp_mars.experiments.stages import Timings

    timings = Timings()
    data = ls.export_stage(tmp_path, reference, "all", timings)
    assert data.name.startswith("lerobot_all_") and (data / "grasp_mars_export.json").is_file()
    assert command_of(data) == (
        f"grasp-mars-export-lerobot --dataset.root={reference} --output_dir={data}"
    )
    assert ls.export_stage(tmp_path, reference, "all", timings) == data
    assert "[cached]" in capsys.readouterr().out
    folder = ls.train_stage(tmp_path, "diffusion_successes", data, 2, 4, 0, timings)
    run = folder.parents[2]
    record = json.loads((run / ls.RECORD).read_text())
    assert record["policy_type"] == "diffusion" and record["steps"] == 2
    assert record["dataset_frames"] == load(exported).num_frames
    assert record["epochs"] == pytest.approx(8 / record["dataset_frames"])
    assert 20e6 < record["parameters"] < 40e6  # the 128-256-512 U-Net, not lerobot's 261 M
    line = command_of(folder)
    assert line == record["command"] and line.startswith("lerobot-train --dataset.repo_id=")
    assert "--policy.down_dims=[128,256,512]" in shlex.split(line)
    assert set(timings.values) == {"lerobot_export", "lerobot_train"}
    mtime = (run / ls.RECORD).stat().st_mtime
    assert ls.train_stage(tmp_path, "diffusion_successes", data, 2, 4, 0) == folder
    assert (run / ls.RECORD).stat().st_mtime == mtime  # cached, not trained again
    out = tmp_path / "eval"
    flags = ["--rounds=1", *SMALL[:2], f"--policy.path={folder}", f"--output_dir={out}"]
    assert eval_cli.main(flags) == 0
    (row,) = json.loads((out / "eval_info.json").read_text())["per_round"]
    assert row["interactions"] == 2
    # an interrupted training (no record) is removed and trained again
    (run / ls.RECORD).unlink()
    assert ls.train_stage(tmp_path, "diffusion_successes", data, 2, 4, 0) == folder
    assert "removing the interrupted stage" in capsys.readouterr().out
    assert (run / ls.RECORD).is_file()


@pytest.mark.integration  # lerobot-train in a subprocess
def test_the_heightmap_view_is_exported_and_our_evaluator_feeds_it(reference, tmp_path):
    """--image=heightmap: the top-down heightmap of each interaction's fresh depth (heights in
    channels 0 and 1, the seen mask in 2); a policy trained on it gets the same view."""
    from grasp_mars.data.lerobot_format import HEIGHTMAP_IMAGE, heightmap_image
    from grasp_mars.perception.heightmap import HEIGHTMAP_CELLS

    out = tmp_path / "hm"
    flags = [f"--dataset.root={reference}", f"--output_dir={out}", "--image=heightmap"]
    assert export_cli.main(flags) == 0
    ds = load(out)
    assert HEIGHTMAP_IMAGE in ds.meta.camera_keys and DEPTH_IMAGE not in ds.meta.features
    src = read_columns(reference, ["episode_index", F.INTERACTION_INDEX, F.DEPTH])
    g = interactions(src)[0]
    want = heightmap_image(src[F.DEPTH][g[0]])
    assert want.shape == (HEIGHTMAP_CELLS, HEIGHTMAP_CELLS, 3)
    assert want[..., 0].max() > 20  # the objects stand centimetres above the table
    assert set(np.unique(want[..., 2])) == {0, 255}  # cells the camera saw, and did not
    np.testing.assert_allclose(ds[int(g[-1])][HEIGHTMAP_IMAGE].numpy(),
                               np.moveaxis(want, -1, 0) / 255.0, atol=1e-6)  # fmt: skip
    run = tmp_path / "act"
    train = Path(sys.executable).with_name("lerobot-train")
    cmd = [str(train), f"--dataset.repo_id=grasp_mars/{out.name}", f"--dataset.root={out}",
           *TINY_ACT, f"--output_dir={run}", "--steps=2", "--batch_size=4", "--num_workers=0",
           "--save_freq=2", "--wandb.enable=false"]  # fmt: skip
    subprocess.run(cmd, check=True, capture_output=True)
    folder = run / "checkpoints" / "last" / "pretrained_model"
    from grasp_mars.policies.lerobot_chunk import LerobotChunkPolicy

    assert LerobotChunkPolicy(folder).view == "heightmap"
    ev = tmp_path / "eval"
    flags = ["--rounds=1", *SMALL[:2], f"--policy.path={folder}", f"--output_dir={ev}"]
    assert eval_cli.main(flags) == 0
    (row,) = json.loads((ev / "eval_info.json").read_text())["per_round"]
    assert row["interactions"] == 2
