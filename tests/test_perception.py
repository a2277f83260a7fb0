"""The depth encoder, its training/encoding/probe commands, and the probe on known answers."""

import json
from pathlib import Path

import numpy as np
import pytest
import torch

from grasp_mars.cli import encode as encode_cli
from grasp_mars.cli import probe_encoder as probe_cli
from grasp_mars.cli import train_encoder as train_cli
from grasp_mars.data import features as F
from grasp_mars.data.loading import read_columns, read_info
from grasp_mars.perception.encoder import DepthEncoder, EncoderConfig
from grasp_mars.perception.probe import ProbeConfig, heatmaps, objects_xy, probe_states


def depth_batch(n=10, seed=0):
    rng = np.random.default_rng(seed)
    return rng.uniform(0.4, 1.2, size=(n, 64, 64)).astype(np.float32)


@pytest.mark.parametrize("head", ["spatial", "linear"])
def test_encoder_shape_and_determinism(head):
    """(N, 64, 64) -> (N, 512); the same input gives the same state, whatever the batch size."""
    torch.manual_seed(0)
    enc = DepthEncoder(EncoderConfig(head=head))
    enc.set_background(np.full((64, 64), 1.2, np.float32))  # the frames are all nearer
    d = depth_batch()
    a = enc.encode(d)
    assert a.shape == (10, 512) and a.dtype == np.float32
    assert np.array_equal(a, enc.encode(d))
    assert np.allclose(a, enc.encode(d, batch_size=3), atol=1e-6)
    assert not np.allclose(a[0], a[1])


@pytest.mark.parametrize("subtract_background", [False, True])
def test_save_load_gives_identical_outputs(tmp_path, subtract_background):
    torch.manual_seed(1)
    enc = DepthEncoder(EncoderConfig(subtract_background=subtract_background))
    enc.set_normalization(0.8, 0.2)
    enc.set_background(depth_batch(1, seed=5)[0])
    enc.save_pretrained(tmp_path / "e")
    again = DepthEncoder.from_pretrained(tmp_path / "e")
    d = depth_batch()
    assert np.array_equal(enc.encode(d), again.encode(d))
    assert float(again.depth_mean_m) == pytest.approx(0.8)
    assert json.loads((tmp_path / "e" / "normalization.json").read_text())["depth_std_m"] == (
        pytest.approx(0.2)
    )


def test_unseen_pixels_read_as_the_empty_cell(tmp_path):
    """clip_unseen: a far-plane pixel (the self filter's, where the arm stood) reads as the
    empty cell; a nearer one (an object) is unchanged. A folder saved before the field reads the
    far-plane pixel as it is."""
    enc = DepthEncoder(EncoderConfig())
    enc.set_background(np.full((64, 64), 0.8, np.float32))
    d = np.full((1, 64, 64), 0.8, np.float32)
    d[0, 10, 10], d[0, 20, 20] = 2.0, 0.75
    rel = enc.relative(torch.as_tensor(d))[0]
    assert float(rel[10, 10]) == 0.0 and float(rel[20, 20]) == pytest.approx(-0.05)
    enc.save_pretrained(tmp_path / "e")
    raw = json.loads((tmp_path / "e" / "config.json").read_text())
    assert raw["clip_unseen"] is True
    del raw["clip_unseen"]
    (tmp_path / "e" / "config.json").write_text(json.dumps(raw))
    old = DepthEncoder.from_pretrained(tmp_path / "e")
    assert old.config.clip_unseen is False
    assert float(old.relative(torch.as_tensor(d))[0, 10, 10]) == pytest.approx(1.2)


def test_the_empty_cell_leaves_the_arms_pixels_out():
    """The background is the table where the arm covered it in most frames, and the far plane
    only where no frame saw anything nearer (open space)."""
    from grasp_mars.training.encoder import empty_cell

    d = np.full((10, 4, 4), 0.8, np.float32)
    d[:, 0, 0] = 2.0  # open space
    d[:8, 1, 1] = 2.0  # the arm, in 8 frames of 10
    d[3, 2, 2] = 0.7  # an object in one frame
    bg = empty_cell(d, far_m=2.0)
    assert bg[0, 0] == 2.0 and bg[1, 1] == pytest.approx(0.8) and bg[2, 2] == pytest.approx(0.8)
    assert np.percentile(d, 90, axis=0)[1, 1] == 2.0  # what a plain percentile would take


def test_bad_depth_and_bad_folders_raise(tmp_path):
    enc = DepthEncoder()
    with pytest.raises(ValueError, match="shape|must be"):
        enc.encode(np.zeros((2, 32, 32), np.float32))
    bad = depth_batch(2)
    bad[0, 3, 3] = np.nan
    with pytest.raises(ValueError, match="NaN"):
        enc.encode(bad)
    enc.save_pretrained(tmp_path / "e")
    (tmp_path / "e" / "normalization.json").unlink()
    with pytest.raises(ValueError, match="missing normalization.json"):
        DepthEncoder.from_pretrained(tmp_path / "e")


def synthetic_env(n, rng):
    e = np.zeros((n, 6, 8))
    e[..., 0] = rng.uniform(0.32, 0.58, (n, 6))
    e[..., 1] = rng.uniform(-0.13, 0.13, (n, 6))
    e[..., 2] = 0.02
    e[..., 7] = rng.uniform(size=(n, 6)) < 0.8
    return e.reshape(n, -1)


def test_probe_recovers_positions_from_a_known_linear_state():
    """States that are a linear function of the objects' heatmap: the probe finds the objects
    within a few mm; states of pure noise do not locate them."""
    rng = np.random.default_rng(0)
    cfg = ProbeConfig()
    e_train, e_test = synthetic_env(2000, rng), synthetic_env(200, rng)
    mix = rng.normal(size=(cfg.grid**2, 512))

    def states(e):
        return heatmaps(objects_xy(e, cfg.max_object_z_m), cfg) @ mix

    good = probe_states(states(e_train), e_train, states(e_test), e_test, cfg)
    noise = probe_states(
        rng.normal(size=(2000, 512)), e_train, rng.normal(size=(200, 512)), e_test, cfg
    )
    assert good["xy_error_m"] < 0.008 and good["heatmap_r2"] > 0.99
    assert noise["xy_error_m"] > 0.04
    assert good["objects_probed"] == sum(len(p) for p in objects_xy(e_test, 0.12))


def test_objects_off_the_table_are_not_probed():
    e = np.zeros((1, 6, 8))
    e[0, 0] = [0.45, 0.0, 0.02, 0, 0, 0, 1, 1]  # on the table
    e[0, 1] = [0.45, 0.05, 0.20, 0, 0, 0, 1, 1]  # carried
    e[0, 2] = [0.45, -0.40, 0.02, 0, 0, 0, 1, 1]  # in the box
    e[0, 3] = [0.40, 0.05, 0.02, 0, 0, 0, 1, 0]  # removed slot
    xy = objects_xy(e.reshape(1, -1), 0.12)
    assert len(xy[0]) == 1 and np.allclose(xy[0][0], [0.45, 0.0])


@pytest.fixture(scope="module")
def trained_encoder(reference, tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("enc") / "e"
    assert (
        train_cli.main(
            [
                f"--dataset.root={reference}",
                f"--output_dir={out}",
                "--steps=60",
                "--log_every=20",
                "--batch_size=32",
            ]
        )
        == 0
    )
    return out


def test_train_encoder_writes_folder_log_and_plot(trained_encoder):
    for name in (
        "config.json",
        "model.safetensors",
        "normalization.json",
        "train_log.jsonl",
        "loss.png",
    ):
        assert (trained_encoder / name).is_file(), name
    log = [json.loads(x) for x in (trained_encoder / "train_log.jsonl").read_text().splitlines()]
    assert [r["step"] for r in log] == [20, 40, 60]
    # single batches are noisy at this length: the held-out loss must fall below its first value
    assert min(r["val_recon"] for r in log[1:]) < log[0]["val_recon"]
    DepthEncoder.from_pretrained(trained_encoder)


def test_train_encoder_on_the_fresh_frames_alone(reference, tmp_path):
    """--frames=fresh trains on the observations that reached the policy, no other frame."""
    out = tmp_path / "e"
    flags = [f"--dataset.root={reference}", f"--output_dir={out}", "--steps=2", "--frames=fresh"]
    assert train_cli.main([*flags, "--batch_size=8"]) == 0
    summary = json.loads((out / "train_summary.json").read_text())
    fresh = read_columns(str(reference), [F.FRESH])[F.FRESH][:, 0]
    assert 0 < fresh.sum() < len(fresh)
    assert summary["frames_train"] + summary["frames_val"] == int(fresh.sum())


def test_encode_adds_state_and_keeps_everything_but_the_camera_image(
    reference, trained_encoder, tmp_path
):
    before = {p: p.stat().st_mtime_ns for p in reference.rglob("*")}
    out = tmp_path / "d2"
    assert (
        encode_cli.main(
            [
                f"--dataset.root={reference}",
                f"--encoder.path={trained_encoder}",
                f"--output_dir={out}",
            ]
        )
        == 0
    )
    src_info, info = read_info(reference), read_info(out)
    assert set(info["features"]) - set(src_info["features"]) == {F.ENV_STATE}
    assert set(src_info["features"]) - set(info["features"]) == {F.DEPTH_VIEW}  # for viewers
    assert info["total_frames"] == src_info["total_frames"]
    keys = [k for k in src_info["features"] if k != F.DEPTH_VIEW]
    a, b = read_columns(reference, keys), read_columns(out, [*keys, F.ENV_STATE])
    for k in keys:
        assert np.array_equal(a[k], b[k]), k
    enc = DepthEncoder.from_pretrained(trained_encoder)
    assert np.allclose(b[F.ENV_STATE], enc.encode(a[F.DEPTH]), atol=1e-6)
    meta = json.loads((out / "meta" / "grasp_mars_encoder.json").read_text())
    assert meta["encoder"]["path"] == str(trained_encoder.resolve())
    assert len(meta["encoder"]["weights_sha256"]) == 64
    assert {p: p.stat().st_mtime_ns for p in reference.rglob("*")} == before


def test_probe_command_reports_trained_and_random(reference, trained_encoder, tmp_path):
    out = tmp_path / "p"
    assert (
        probe_cli.main(
            [
                f"--dataset.root={reference}",
                f"--encoder.path={trained_encoder}",
                f"--output_dir={out}",
                "--frames=all",
                "--test_fraction=0.34",
            ]
        )
        == 0
    )
    report = json.loads((out / "probe.json").read_text())
    assert np.isfinite(report["trained_xy_error_m"]) and np.isfinite(report["random_xy_error_m"])
    assert report["episodes_test"] == 1 and report["trained"]["objects_probed"] > 0


def test_bad_inputs_are_one_line_errors(reference, trained_encoder, tmp_path, capsys):
    missing = tmp_path / "broken_encoder"
    missing.mkdir()
    (missing / "config.json").write_text("{}")
    cases = [
        (
            encode_cli,
            [
                f"--dataset.root={reference}",
                f"--encoder.path={missing}",
                f"--output_dir={tmp_path / 'x'}",
            ],
            "missing",
        ),
        (
            train_cli,
            [f"--dataset.root={tmp_path}", f"--output_dir={tmp_path / 'y'}"],
            "not a finalized LeRobot dataset",
        ),
        (
            train_cli,
            [
                f"--dataset.root={reference}",
                f"--output_dir={tmp_path / 'z'}",
                "--encoder.height=32",
                "--encoder.width=32",
            ],
            "encoder expects",
        ),
    ]
    for module, argv, message in cases:
        capsys.readouterr()
        assert module.main(argv) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and message in err[0], err
    assert not (tmp_path / "x").exists() and not (tmp_path / "z").exists()
