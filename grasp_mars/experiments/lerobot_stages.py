"""lerobot's own ACT and Diffusion Policy as stages of ``grasp-mars-reproduce``: the dataset
exported for them (``grasp-mars-export-lerobot``), trained by ``lerobot-train`` (lerobot's entry
point, run as a subprocess, nothing of it rewritten here), and evaluated like every policy.

Each baseline is a policy type, the interactions it imitates and the view it sees (its row of
:data:`grasp_mars.experiments.methods.METHODS`): ACT on every recorded interaction, ACT on the
successful ones only (filtered BC), Diffusion Policy on the successful ones, all three on the
depth image (the report's rows), and ACT on the successful ones seeing the top-down heightmap
(on request).
Both predict a 16-step chunk from one observation, the shape of the problem, and are sized to
this machine (:data:`POLICY_FLAGS`): lerobot's default ACT
(52 M parameters) runs 1.6 steps/s at batch 8 on 2 CPU cores, its default Diffusion Policy
(261 M) 6.8 s a step at batch 32. No pretrained backbone weights: nothing is downloaded.

A training folder is complete when ``lerobot-train`` finished and :data:`RECORD` is written
(the command, its wall time, the policy's size); an interrupted one is trained again from the
start, as lerobot-train refuses an existing output folder.
"""

from __future__ import annotations

import json
import os
import shlex
import subprocess
import sys
import time
from pathlib import Path

from grasp_mars.apps.export_lerobot import EXPORT_FILE, ExportConfig, export
from grasp_mars.data.loading import DatasetSpec
from grasp_mars.experiments.methods import METHODS
from grasp_mars.experiments.stages import Timings, done, fresh, key
from grasp_mars.io import UserError, read_json_dict, write_json

COMMON_FLAGS = (
    "--policy.device=cpu",
    "--policy.push_to_hub=false",
    "--policy.pretrained_backbone_weights=null",
    "--wandb.enable=false",
)
POLICY_FLAGS: dict[str, tuple[str, ...]] = {
    # a 16-step chunk executed whole; 16 M parameters (2 encoder layers of width 256, a
    # 1-layer decoder as lerobot's default, the VAE encoder 2 layers); lr 1e-4 for the
    # backbone too, as it starts from scratch
    "act": (
        "--policy.chunk_size=16",
        "--policy.n_action_steps=16",
        "--policy.dim_model=256",
        "--policy.dim_feedforward=1024",
        "--policy.n_encoder_layers=2",
        "--policy.n_vae_encoder_layers=2",
        "--policy.optimizer_lr=1e-4",
        "--policy.optimizer_lr_backbone=1e-4",
    ),
    # one observation, a 16-step horizon executed whole (no frame of it dropped at an
    # episode's end: an interaction is an episode); a 28 M-parameter U-Net
    "diffusion": (
        "--policy.n_obs_steps=1",
        "--policy.horizon=16",
        "--policy.n_action_steps=16",
        "--policy.drop_n_last_frames=0",
        "--policy.down_dims=[128,256,512]",
    ),
}
"""lerobot-train flags per policy type, besides :data:`COMMON_FLAGS`."""

RECORD = "grasp_mars_lerobot_train.json"
"""Written into a training folder when lerobot-train finished: command, wall time, size."""
PRETRAINED = Path("checkpoints") / "last" / "pretrained_model"
"""The policy folder inside a lerobot-train output (what grasp-mars-eval --policy.path reads)."""


def export_stage(
    root: Path, data_dir: Path, episodes: str, timings: Timings | None, image: str = "depth"
) -> Path:
    """``data_dir`` exported for lerobot (``episodes`` all | successes, ``image`` depth |
    heightmap) into ``root``."""
    view = {} if image == "depth" else {"i": image}
    out = root / f"lerobot_{episodes}_{key(d=data_dir.name, e=episodes, **view)}"
    if done(out, EXPORT_FILE):
        return out
    fresh(out)
    t0 = time.perf_counter()
    spec = DatasetSpec(root=str(data_dir))
    export(ExportConfig(dataset=spec, output_dir=str(out), episodes=episodes, image=image))
    if timings is not None:
        timings.add("lerobot_export", time.perf_counter() - t0)
    return out


def train_command(data: Path, policy: str, out: Path, steps: int, batch: int, seed: int) -> list:
    """lerobot-train's arguments (without the program) for one baseline."""
    return [
        f"--dataset.repo_id=grasp_mars/{data.name}",
        f"--dataset.root={data}",
        f"--policy.type={policy}",
        *COMMON_FLAGS,
        *POLICY_FLAGS[policy],
        f"--output_dir={out}",
        f"--steps={steps}",
        f"--batch_size={batch}",
        "--num_workers=2",
        f"--log_freq={max(1, steps // 10)}",
        f"--save_freq={steps}",
        f"--seed={seed}",
    ]


def _parameters(folder: Path) -> int:
    """Learnable parameters of a saved lerobot policy (as lerobot-train counts them)."""
    from lerobot.configs.policies import PreTrainedConfig

    from grasp_mars.policies.lerobot_chunk import lerobot_model

    policy = lerobot_model(PreTrainedConfig.from_pretrained(str(folder)), folder)
    return int(sum(p.numel() for p in policy.parameters() if p.requires_grad))


def train_stage(
    root: Path,
    name: str,
    data: Path,
    steps: int,
    batch: int,
    seed: int,
    timings: Timings | None = None,
) -> Path:
    """lerobot-train the baseline ``name`` on the exported ``data`` into ``root`` unless done;
    returns its policy folder (``.../checkpoints/last/pretrained_model``)."""
    policy = METHODS[name].policy
    flags = POLICY_FLAGS[policy]
    out = root / f"{name}_{key(x=data.name, steps=steps, b=batch, seed=seed, f=list(flags))}"
    if done(out, RECORD):
        return out / PRETRAINED
    fresh(out)
    args = train_command(data, policy, out, steps, batch, seed)
    print(f"lerobot-train {name}: {steps} steps, batch {batch}, seed {seed} -> {out}")
    wall = _lerobot_train(args, out, name)
    exported = read_json_dict(data / EXPORT_FILE, "export record")["stats"]
    record = {
        "command": shlex.join(["lerobot-train", *args]),
        "baseline": name,
        "policy_type": policy,
        "episodes": exported["selection"],
        "dataset": str(data),
        "dataset_episodes": exported["episodes"],
        "dataset_frames": exported["frames"],
        "steps": steps,
        "batch_size": batch,
        "seed": seed,
        "epochs": steps * batch / exported["frames"],
        "parameters": _parameters(out / PRETRAINED),
        "wall_s": wall,
    }
    return _recorded(out, record, timings)


def _lerobot_train(args: list[str], out: Path, name: str, threads: int | None = None) -> float:
    """lerobot-train (lerobot's entry point, run as a subprocess) with ``args``, writing into
    ``out`` (``threads``: its torch threads, default torch's); returns its wall time. UserError
    unless it finished and wrote its policy folder."""
    env = {**os.environ, "WANDB_MODE": "disabled"}  # offline: grasp_mars/__init__.py
    if threads:
        env["OMP_NUM_THREADS"] = str(threads)
    t0 = time.perf_counter()
    run = subprocess.run([sys.executable, "-m", "lerobot.scripts.lerobot_train", *args], env=env)
    wall = time.perf_counter() - t0
    if run.returncode != 0 or not (out / PRETRAINED / "config.json").is_file():
        raise UserError(f"lerobot-train of {name} failed (exit {run.returncode}); see its output")
    return wall


def _recorded(out: Path, record: dict, timings: Timings | None) -> Path:
    """Write a finished training's :data:`RECORD` (what makes its folder complete) and its
    time; returns its policy folder."""
    write_json(out / RECORD, record)
    if timings is not None:
        timings.add("lerobot_train", record["wall_s"])
    return out / PRETRAINED


def training_record(policy_dir: str | Path) -> dict | None:
    """The :data:`RECORD` of a lerobot policy folder (``.../checkpoints/last/pretrained_model``)
    or of its training folder; None for any other folder."""
    p = Path(policy_dir)
    for folder in (p, *p.parents[:3]):
        if (folder / RECORD).is_file():
            return json.loads((folder / RECORD).read_text())
    return None


def view_stage(root: Path, encoded: Path, segments: str, timings: Timings | None) -> Path:
    """The chunk view (``segments`` chunks) of the encoded dataset ``encoded``, exported into
    ``root`` unless done: what lerobot-train trains a grasp_mars model on."""
    out = root / f"chunks_{key(d=encoded.name, s=segments)}"
    if done(out, EXPORT_FILE):
        return out
    fresh(out)
    t0 = time.perf_counter()
    spec = DatasetSpec(root=str(encoded))
    export(ExportConfig(dataset=spec, output_dir=str(out), view="chunks", segments=segments))
    if timings is not None:
        timings.add("lerobot_export", time.perf_counter() - t0)
    return out


def _flag(value) -> str:
    """A config value as a draccus command-line value."""
    if isinstance(value, bool):
        return str(value).lower()
    if value is None:
        return "null"
    if isinstance(value, list | tuple):
        return "[" + ",".join(_flag(v) for v in value) + "]"
    return str(value)


POLICY_BOOKKEEPING = ("type", "input_features", "output_features", "pretrained_path", "device")
"""Config fields lerobot-train fills or the command names itself (not passed as flags)."""


def policy_flags(config) -> list[str]:
    """``--policy.*`` flags that make lerobot-train build ``config``: its type and every field
    that differs from the type's defaults."""
    import draccus

    ours, defaults = draccus.encode(config), draccus.encode(type(config)())
    flags = [f"--policy.type={config.type}", "--policy.device=cpu", "--policy.push_to_hub=false"]
    for name, value in ours.items():
        if name not in POLICY_BOOKKEEPING and defaults.get(name) != value:
            flags.append(f"--policy.{name}={_flag(value)}")
    return flags


def grasp_mars_train_stage(out: Path, view: Path, tcfg, timings: Timings | None = None) -> Path:
    """lerobot-train of the grasp_mars model ``tcfg`` (a grasp-mars-train TrainConfig: policy,
    steps, batch size, seed) on chunk view ``view`` into ``out`` unless done; returns its policy
    folder. Two data workers, one thread each (on 2 cores 1.6x faster than loading in the
    training process: lerobot's loader costs ~3 ms a sample here, make bench's view section)."""
    if done(out, RECORD):
        return out / PRETRAINED
    fresh(out)
    steps, batch = tcfg.steps, tcfg.batch_size
    args = [
        f"--dataset.repo_id=grasp_mars/{view.name}",
        f"--dataset.root={view}",
        *policy_flags(tcfg.policy),
        f"--output_dir={out}",
        f"--steps={steps}",
        f"--batch_size={batch}",
        "--num_workers=2",
        f"--log_freq={max(1, steps // 10)}",
        f"--save_freq={steps}",
        f"--seed={tcfg.seed}",
        "--wandb.enable=false",
    ]
    print(f"lerobot-train {tcfg.policy.type}: {steps} steps, batch {batch} -> {out}")
    wall = _lerobot_train(args, out, tcfg.policy.type, threads=1)
    from grasp_mars.policies.factory import load_pretrained

    exported = read_json_dict(view / EXPORT_FILE, "export record")["stats"]
    model = load_pretrained(out / PRETRAINED)  # actor and critic (encoder and MARS: frozen)
    record = {
        "command": shlex.join(["lerobot-train", *args]),
        "policy_type": tcfg.policy.type,
        "episodes": f"{exported['segments']} chunks",
        "dataset": str(view),
        "dataset_episodes": exported["frames"],  # (the training report's "interactions")
        "dataset_frames": exported["frames"],
        "dataset_rounds": exported["episodes"],
        "steps": steps,
        "batch_size": batch,
        "seed": tcfg.seed,
        "epochs": steps * batch / exported["frames"],
        "parameters": int(sum(p.numel() for p in model.parameters() if p.requires_grad)),
        "wall_s": wall,
    }
    return _recorded(out, record, timings)
