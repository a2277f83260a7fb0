"""The report's commands are each stage's recorded config: quoted as the flags that differ
from the command's defaults, and parsed back (as the console script would) to that config."""

from __future__ import annotations

import json
from dataclasses import asdict
from pathlib import Path

import draccus
import pytest

from grasp_mars.analysis.encoder_probe import ProbeEncoderConfig
from grasp_mars.analysis.mars_analysis import AnalyzeMarsConfig, PolicyPath
from grasp_mars.apps.evaluate import EvalConfig
from grasp_mars.apps.generate import GenerateConfig
from grasp_mars.data.loading import DatasetSpec
from grasp_mars.experiments import commands
from grasp_mars.experiments.reproduce import ReproduceConfig
from grasp_mars.experiments.stages import policy_config
from grasp_mars.io import UserError, config_to_dict, flat, write_json
from grasp_mars.perception.encoded import EncoderPath
from grasp_mars.policies.factory import PolicySpec
from grasp_mars.training.encoder import TrainEncoderConfig
from grasp_mars.training.train import TrainConfig


def _train_record(cfg) -> dict:
    """What grasp_mars.training.loop.run writes to train_config.json."""
    return json.loads(json.dumps(draccus.encode(cfg), default=str))


def _flags(line: str) -> dict[str, str]:
    return dict(t.removeprefix("--").split("=", 1) for t in line.split()[1:])


def _round_trip(line: str, recorded: dict, left_out: tuple[str, ...] = ("resume",)) -> None:
    """Parsing ``line`` back gives ``recorded`` in every recorded field but ``left_out``."""
    _, cfg = commands.parse(line)
    got = commands._encoded(cfg)
    want = {k: v for k, v in flat(recorded).items() if k not in left_out}
    assert {k: got[k] for k in want} == want


@pytest.mark.parametrize(
    "kind, fields",
    [
        ("mars", {"encoder_states": "endpoints", "use_scale": False}),
        ("mars_td3bc", {"mars_path": "outputs/r/mars_mars_0a1b2c3d", "alpha": 10.0}),
        ("multistep_td3bc", {"alpha": 2.5, "hidden_dims": [64, 32]}),
    ],
)
def test_a_recorded_training_is_quoted_and_parses_back(tmp_path, kind, fields):
    cfg = TrainConfig(
        dataset=DatasetSpec(root="outputs/r/encoded_5e6f7a8b"),
        policy=policy_config(kind, **fields),
        steps=40,
        seed=3,
        save_every=1000,
        output_dir=str(tmp_path / kind),
    )
    folder = tmp_path / kind
    folder.mkdir()
    write_json(folder / "train_config.json", _train_record(cfg))
    line = commands.command_of(folder)
    prog, first, *_ = line.split()
    assert prog == "grasp-mars-train" and first == f"--policy.type={kind}"
    flags = _flags(line)
    # recorded non-defaults appear with their recorded values ...
    assert flags["steps"] == "40" and flags["seed"] == "3"
    assert flags["dataset.root"] == "outputs/r/encoded_5e6f7a8b"
    if kind == "mars":
        assert flags["policy.encoder_states"] == "endpoints"
        assert flags["policy.use_scale"] == "false"
    if kind == "mars_td3bc":
        assert flags["policy.alpha"] == "10.0"
        assert flags["policy.mars_path"] == "outputs/r/mars_mars_0a1b2c3d"
    if kind == "multistep_td3bc":
        assert flags["policy.hidden_dims"] == "[64,32]"
        assert "policy.alpha" not in flags  # 2.5 is the type's default
    # ... the defaults (the command's and the policy type's) do not
    assert {"batch_size", "save_every", "val_fraction", "resume", "policy.device"}.isdisjoint(flags)
    _round_trip(line, _train_record(cfg))


def _generate(folder: Path) -> None:
    cfg = GenerateConfig(output_dir=str(folder), rounds=40, workers=2, seed=3)
    cfg.policy.random.pick = "depth"
    cfg.repo_id = f"grasp_mars/{folder.name}"  # as generate fills it in
    write_json(folder / "generate_config.json", {"config": config_to_dict(cfg), "versions": {}})


def _train_encoder(folder: Path) -> None:
    cfg = TrainEncoderConfig(
        dataset=DatasetSpec(root="outputs/r/dataset_1"), output_dir=str(folder), steps=30
    )
    write_json(folder / "train_config.json", _train_record(cfg))


def _probe(folder: Path) -> None:
    cfg = ProbeEncoderConfig(
        dataset=DatasetSpec(root="outputs/r/dataset_1"),
        encoder=EncoderPath(path="outputs/r/encoder_2"),
        output_dir=str(folder),
        frames="all",
        test_fraction=0.25,
    )
    write_json(folder / "probe.json", {"trained_xy_error_m": 0.01, "config": asdict(cfg)})


def _analysis(folder: Path) -> None:
    cfg = AnalyzeMarsConfig(
        policy=PolicyPath(path="outputs/r/mars_mars_3"),
        dataset=DatasetSpec(root="outputs/r/encoded_4"),
        output_dir=str(folder),
    )
    write_json(folder / "mars_analysis.json", {"config": asdict(cfg) | {"val_fraction": 0.1}})


def _eval(folder: Path) -> None:
    cfg = EvalConfig(
        policy=PolicySpec(type="random"), rounds=3, seed=2, output_dir=str(folder), rerun=True
    )
    cfg.policy.random.pick = "depth"
    write_json(folder / "eval_info.json", {"aggregated": {}, "config": config_to_dict(cfg)})


RECORDS = {
    "generate": (
        _generate,
        "grasp-mars-generate",
        {"rounds": "40", "workers": "2", "seed": "3", "policy.random.pick": "depth"},
        {"repo_id", "policy.type", "scene.objects"},  # the derived repo id is the default's
    ),
    "train_encoder": (
        _train_encoder,
        "grasp-mars-train-encoder",
        {"steps": "30", "dataset.root": "outputs/r/dataset_1"},
        {"batch_size", "lr"},
    ),
    "probe": (
        _probe,
        "grasp-mars-probe-encoder",
        {"frames": "all", "test_fraction": "0.25", "encoder.path": "outputs/r/encoder_2"},
        {"random_seed", "probe.grid"},
    ),
    "analysis": (
        _analysis,
        "grasp-mars-analyze-mars",
        {"policy.path": "outputs/r/mars_mars_3", "val_fraction": "0.1"},
        {"seed", "tsne_points"},
    ),
    "eval": (
        _eval,
        "grasp-mars-eval",
        {"policy.type": "random", "rounds": "3", "seed": "2", "rerun": "true"},
        {"scene.layout", "policy.path", "interactions"},
    ),
}


@pytest.mark.parametrize("name", list(RECORDS))
def test_every_stage_record_is_quoted_and_parses_back(tmp_path, name):
    write, prog, shown, hidden = RECORDS[name]
    folder = tmp_path / name
    folder.mkdir()
    write(folder)
    line = commands.command_of(folder)
    flags = _flags(line)
    assert line.split()[0] == prog
    assert {k: flags.get(k) for k in shown} == shown
    assert hidden.isdisjoint(flags)
    _, rec, left_out = commands.recorded_config(folder)
    _round_trip(line, rec, ("resume", *left_out))


def test_an_encoded_dataset_quotes_its_source_and_encoder(tmp_path):
    folder = tmp_path / "encoded"
    (folder / "meta").mkdir(parents=True)
    meta = {"encoder": {"path": "/data/enc"}, "source_dataset": "/data/my set"}
    write_json(folder / "meta" / "grasp_mars_encoder.json", meta)
    line = commands.command_of(folder)
    # a path with a space is quoted for the shell, and comes back whole
    assert line.startswith("grasp-mars-encode '--dataset.root=/data/my set' ")
    _, cfg = commands.parse(line)
    assert (cfg.dataset.root, cfg.encoder.path) == ("/data/my set", "/data/enc")
    assert cfg.output_dir == str(folder)


def test_a_folder_without_a_record_is_named(tmp_path):
    with pytest.raises(UserError, match="records no config") as e:
        commands.command_of(tmp_path)
    assert str(tmp_path) in str(e.value)


def test_the_reproduce_line_lists_only_changed_flags():
    cfg = ReproduceConfig(
        dataset_rounds=40, seeds=[0, 1], variants=["mars"], overwrite_results=True
    )
    rec = asdict(cfg)  # as the report records it
    line = commands.command_line(
        "grasp-mars-reproduce", rec, ("overwrite_results",), ReproduceConfig
    )
    assert line == "grasp-mars-reproduce --dataset_rounds=40 --seeds=[0,1] --variants=[mars]"
    cfg.backend, cfg.ray.address = "ray", "auto"
    line = commands.command_line(
        "grasp-mars-reproduce", asdict(cfg), ("overwrite_results",), ReproduceConfig
    )
    assert line == (
        "grasp-mars-reproduce --backend=ray --ray.address=auto --dataset_rounds=40 "
        "--seeds=[0,1] --variants=[mars]"
    )
    _, back = commands.parse(line, ReproduceConfig)
    assert (back.dataset_rounds, back.seeds, back.variants) == (40, [0, 1], ["mars"])
    assert commands.command_line("grasp-mars-reproduce", {}, (), ReproduceConfig) == (
        "grasp-mars-reproduce"
    )
