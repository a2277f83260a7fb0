"""Training and policy folders under misuse: every bad input is one line naming the file or flag
at fault, a non-zero exit, no new output folder and nothing overwritten; resume is exact."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest
import torch
from safetensors.torch import load_file

from grasp_mars.cli import encode as encode_cli
from grasp_mars.cli import eval as eval_cli
from grasp_mars.cli import train as train_cli
from grasp_mars.cli import train_encoder as train_encoder_cli
from grasp_mars.perception.encoder import DepthEncoder, EncoderConfig

MARS = [
    "--policy.type=mars",
    "--policy.hidden_dim=32",
    "--policy.encoder_states=endpoints",
    "--batch_size=8",
    "--log_every=5",
]
TD3BC = [
    "--policy.type=td3bc",
    "--policy.hidden_dims=[32,32]",
    "--batch_size=16",
    "--log_every=5",
    "--save_every=0",
]


def _one_line_error(capsys, *needles: str) -> str:
    err = [x for x in capsys.readouterr().err.splitlines() if x.strip() and "%|" not in x]
    assert len(err) == 1, err
    for n in needles:
        assert n in err[0], (n, err[0])
    return err[0]


@pytest.fixture(scope="module")
def mars_run(encoded_reference, tmp_path_factory) -> Path:
    """A MARS run of 10 steps with a checkpoint at step 5 (read-only: copy it to change it)."""
    out = tmp_path_factory.mktemp("mars_run") / "run"
    args = [*MARS, f"--dataset.root={encoded_reference}", f"--output_dir={out}"]
    assert train_cli.main([*args, "--steps=10", "--save_every=5"]) == 0
    return out


@pytest.fixture(scope="module")
def td3bc_folder(encoded_reference, tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("td3bc_run") / "run"
    assert train_cli.main([*TD3BC, f"--dataset.root={encoded_reference}", f"--output_dir={out}",
                           "--steps=4"]) == 0  # fmt: skip
    return out


def _resume(run: Path, root: Path, *extra: str) -> int:
    return train_cli.main(
        [
            *MARS,
            f"--dataset.root={root}",
            f"--output_dir={run}",
            "--steps=15",
            "--save_every=5",
            "--resume=true",
            *extra,
        ]  # fmt: skip
    )


def test_resume_equals_an_uninterrupted_run(mars_run, encoded_reference, tmp_path):
    """10 steps then a resume to 15 give the very weights of 15 steps in one go."""
    resumed = tmp_path / "resumed"
    shutil.copytree(mars_run, resumed)
    assert _resume(resumed, encoded_reference) == 0
    whole = tmp_path / "whole"
    args = [*MARS, f"--dataset.root={encoded_reference}", f"--output_dir={whole}"]
    assert train_cli.main([*args, "--steps=15", "--save_every=5"]) == 0
    a, b = load_file(resumed / "model.safetensors"), load_file(whole / "model.safetensors")
    assert a.keys() == b.keys()
    assert all(torch.equal(a[k], b[k]) for k in a)


def test_a_moved_run_resumes(mars_run, encoded_reference, tmp_path):
    """The folder's location is not part of the run: a copy elsewhere resumes."""
    moved = tmp_path / "elsewhere" / "renamed"
    shutil.copytree(mars_run, moved)
    assert _resume(moved, encoded_reference) == 0
    assert json.loads((moved / "train_summary.json").read_text())["steps"] == 15


def test_resume_names_the_differing_flag(mars_run, encoded_reference, tmp_path, capsys):
    run = tmp_path / "run"
    shutil.copytree(mars_run, run)
    before = sorted(p.name for p in run.rglob("*"))
    assert _resume(run, encoded_reference, "--policy.kl_weight=0.25") == 2
    _one_line_error(capsys, "policy.kl_weight")
    assert sorted(p.name for p in run.rglob("*")) == before


class _Marker:
    """Unpickling this runs ``Path.touch(marker)``: code in a checkpoint."""

    def __init__(self, path: Path):
        self.path = path

    def __reduce__(self):
        return (Path.touch, (self.path,))


def test_a_crafted_checkpoint_cannot_run_code(mars_run, encoded_reference, tmp_path, capsys):
    """training_state.pt is loaded with weights_only=True: a pickle with code is refused."""
    run = tmp_path / "run"
    shutil.copytree(mars_run, run)
    marker = tmp_path / "pwned"
    state = run / "checkpoints" / "000010" / "training_state.pt"
    torch.save({"step": 10, "trainer": _Marker(marker), "numpy_rng": {}, "torch_rng": 0}, state)
    assert _resume(run, encoded_reference) == 2
    _one_line_error(capsys, "training_state.pt")
    assert not marker.exists()


def test_a_truncated_checkpoint_is_one_line(mars_run, encoded_reference, tmp_path, capsys):
    run = tmp_path / "run"
    shutil.copytree(mars_run, run)
    state = run / "checkpoints" / "000010" / "training_state.pt"
    state.write_bytes(state.read_bytes()[:200])
    assert _resume(run, encoded_reference) == 2
    _one_line_error(capsys, "training_state.pt")


def test_a_garbage_last_pointer_is_one_line(mars_run, encoded_reference, tmp_path, capsys):
    run = tmp_path / "run"
    shutil.copytree(mars_run, run)
    (run / "checkpoints" / "last").write_text("\x00garbage\n")
    assert _resume(run, encoded_reference) == 2
    _one_line_error(capsys, "checkpoints/last")


def test_train_log_is_strict_json(mars_run):
    """Every log line parses without NaN/Infinity tokens."""

    def refuse(token):
        raise ValueError(token)

    lines = (mars_run / "train_log.jsonl").read_text().splitlines()
    rows = [json.loads(x, parse_constant=refuse) for x in lines]
    assert [r["step"] for r in rows] == [5, 10]


@pytest.fixture(scope="module")
def nan_dataset(reference, tmp_path_factory) -> Path:
    """``reference`` encoded by an encoder whose head weights are NaN: NaN states."""
    root = tmp_path_factory.mktemp("nan")
    enc = DepthEncoder(EncoderConfig(subtract_background=False))
    with torch.no_grad():
        next(enc.head.parameters()).fill_(float("nan"))
    enc.save_pretrained(root / "encoder")
    out = root / "encoded"
    assert encode_cli.main([f"--dataset.root={reference}", f"--encoder.path={root / 'encoder'}",
                            f"--output_dir={out}"]) == 0  # fmt: skip
    return out


@pytest.mark.parametrize("args", [TD3BC, MARS], ids=["td3bc", "mars"])
def test_a_nan_dataset_is_refused_before_any_folder(nan_dataset, args, tmp_path, capsys):
    out = tmp_path / "out"
    assert train_cli.main([*args, f"--dataset.root={nan_dataset}", f"--output_dir={out}",
                           "--steps=3"]) == 2  # fmt: skip
    _one_line_error(capsys, "observation.environment_state", "NaN")
    assert not out.exists()


def test_a_diverging_run_stops_and_writes_no_model(encoded_reference, tmp_path, capsys):
    """A loss that turns non-finite stops the run with the step named; no final model."""
    out = tmp_path / "out"
    args = [*TD3BC, f"--dataset.root={encoded_reference}", f"--output_dir={out}", "--steps=40",
            "--policy.critic_lr=1e30", "--log_every=1"]  # fmt: skip
    assert train_cli.main(args) == 2
    line = _one_line_error(capsys, "diverged", "at step")
    assert int(line.split("at step ")[1].split(";")[0]) <= 40
    assert not (out / "model.safetensors").exists()
    for row in (out / "train_log.jsonl").read_text().splitlines():
        assert all(np.isfinite(v) for v in json.loads(row).values() if isinstance(v, float))


def _copy_dataset(src: Path, dst: Path) -> Path:
    shutil.copytree(src, dst)
    return dst


def test_dataset_without_features_is_one_line(encoded_reference, tmp_path, capsys):
    root = _copy_dataset(encoded_reference, tmp_path / "d")
    info = json.loads((root / "meta" / "info.json").read_text())
    info.pop("features")
    (root / "meta" / "info.json").write_text(json.dumps(info))
    out = tmp_path / "out"
    assert train_cli.main([*TD3BC, f"--dataset.root={root}", f"--output_dir={out}"]) == 2
    _one_line_error(capsys, "info.json", "features")
    assert not out.exists()


def test_dataset_with_a_corrupt_episodes_parquet_is_one_line(encoded_reference, tmp_path, capsys):
    root = _copy_dataset(encoded_reference, tmp_path / "d")
    ep = sorted((root / "meta" / "episodes").rglob("*.parquet"))[0]
    ep.write_bytes(b"not a parquet file")
    with pytest.raises(Exception):  # noqa: B017 (the premise: lerobot cannot read it either)
        pq.read_metadata(ep)
    out = tmp_path / "out"
    assert train_cli.main([*TD3BC, f"--dataset.root={root}", f"--output_dir={out}"]) == 2
    _one_line_error(capsys, ep.name)
    assert not out.exists()


def _eval(folder: Path, out: Path) -> int:
    return eval_cli.main([f"--policy.path={folder}", "--rounds=1", f"--output_dir={out}"])


def test_policy_with_a_corrupt_nested_encoder_is_one_line(td3bc_folder, tmp_path, capsys):
    folder = tmp_path / "p"
    shutil.copytree(td3bc_folder, folder)
    (folder / "encoder" / "model.safetensors").write_bytes(b"\x00" * 64)
    out = tmp_path / "ev"
    assert _eval(folder, out) == 2
    _one_line_error(capsys, "model.safetensors")
    assert not out.exists()


@pytest.mark.parametrize(
    "edit,needle",
    [({"no_such_field": 1}, "no_such_field"), ({"alpha": "lots"}, "alpha")],
    ids=["unknown_field", "wrong_type"],
)
def test_policy_config_errors_are_one_line(td3bc_folder, tmp_path, capsys, edit, needle):
    folder = tmp_path / "p"
    shutil.copytree(td3bc_folder, folder)
    cfg = json.loads((folder / "config.json").read_text()) | edit
    (folder / "config.json").write_text(json.dumps(cfg))
    out = tmp_path / "ev"
    assert _eval(folder, out) == 2
    _one_line_error(capsys, "config.json")
    assert not out.exists()


def test_encoder_training_checkpoints_and_resumes_exactly(reference, tmp_path):
    """The encoder goes through the same loop: 4 steps then 2 more equal 6 in one go."""
    common = [f"--dataset.root={reference}", "--batch_size=4", "--log_every=2", "--save_every=2",
              "--encoder.subtract_background=false", "--foreground_weight=0"]  # fmt: skip
    part, whole = tmp_path / "part", tmp_path / "whole"
    assert train_encoder_cli.main([*common, f"--output_dir={part}", "--steps=4"]) == 0
    assert (part / "checkpoints" / "last").read_text().strip() == "4"
    assert train_encoder_cli.main([*common, f"--output_dir={part}", "--steps=6",
                                   "--resume=true"]) == 0  # fmt: skip
    assert train_encoder_cli.main([*common, f"--output_dir={whole}", "--steps=6"]) == 0
    a, b = load_file(part / "model.safetensors"), load_file(whole / "model.safetensors")
    assert all(torch.equal(a[k], b[k]) for k in a)
    assert DepthEncoder.from_pretrained(part).config.state_dim == EncoderConfig().state_dim


def test_an_encoder_changed_since_it_encoded_the_dataset_is_refused(encoded_reference, tmp_path):
    """meta/grasp_mars_encoder.json records the encoder's weights digest; a policy bundles the
    encoder its path holds, so one modified since (not the one that made the training states)
    is refused by name, before any training."""
    from grasp_mars.io import UserError
    from grasp_mars.perception.encoded import ENCODER_META, dataset_encoder

    meta = json.loads((encoded_reference / "meta" / ENCODER_META).read_text())
    enc = tmp_path / "encoder"
    shutil.copytree(meta["encoder"]["path"], enc)
    root = tmp_path / "ds"
    (root / "meta").mkdir(parents=True)
    meta["encoder"]["path"] = str(enc)
    (root / "meta" / ENCODER_META).write_text(json.dumps(meta))
    assert dataset_encoder(root) == enc
    model = DepthEncoder.from_pretrained(enc)
    with torch.no_grad():
        next(model.parameters()).add_(1.0)
    model.save_pretrained(enc)
    with pytest.raises(UserError, match="is not the one that encoded"):
        dataset_encoder(root)


def test_a_disk_too_full_for_the_checkpoints_or_the_replays_is_one_line(
    encoded_reference, tmp_path, capsys, monkeypatch
):
    """Checked before any folder: training needs room for its checkpoints, an evaluation with
    replays for them (their size is known up front)."""
    import collections

    usage = collections.namedtuple("usage", "total used free")
    monkeypatch.setattr(shutil, "disk_usage", lambda p: usage(10**9, 10**9 - 500_000, 500_000))
    out = tmp_path / "run"
    rc = train_cli.main([*MARS, f"--dataset.root={encoded_reference}", f"--output_dir={out}",
                         "--steps=2"])  # fmt: skip
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1 and "the checkpoints need at least" in err[0], err
    assert "0.5 MB free; free space" in err[0] and not out.exists()
    ev = tmp_path / "ev"
    flags = ["--rounds=20", "--rerun=true", f"--output_dir={ev}"]
    assert eval_cli.main(flags) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "20 rounds' results need at least 41.0 MB" in err[0], err
    assert not ev.exists()
    monkeypatch.setattr(shutil, "disk_usage", lambda p: usage(10**12, 0, 10**12))
    assert train_cli.main([*MARS, f"--dataset.root={encoded_reference}", f"--output_dir={out}",
                           "--steps=2"]) == 0  # fmt: skip


def test_a_training_folder_that_cannot_be_made_is_one_line(encoded_reference, tmp_path, capsys):
    """An OSError making the output folder (a read-only disk; here a parent that is a file,
    which root cannot write through either) is one line for train and train-encoder too."""
    parent = tmp_path / "a_file"
    parent.write_text("")
    runs = [
        (train_cli, [*MARS, f"--dataset.root={encoded_reference}", "--steps=2"]),
        (train_encoder_cli, [f"--dataset.root={encoded_reference}", "--steps=2"]),
    ]
    for cli, flags in runs:
        rc = cli.main([*flags, f"--output_dir={parent}/x"])
        err = capsys.readouterr().err.strip().splitlines()
        assert rc == 2 and len(err) == 1 and "Not a directory" in err[0], err
