"""Shared fixtures: one kinematics model per session, and a fake arm for executor tests."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest
import torch

from grasp_mars.control.kinematics import ArmKinematics
from grasp_mars.sim.robot import OBSERVE_Q_RAD


@pytest.fixture(scope="session")
def kin() -> ArmKinematics:
    return ArmKinematics()


class FakeArm:
    """A perfect position-controlled arm: joints jump to the command every step."""

    dt_s = 1.0 / 240.0

    def __init__(self, kin: ArmKinematics):
        self.kin = kin
        self.q = OBSERVE_Q_RAD.copy()
        self.sim_time_s = 0.0
        self.closed = False
        self.commands: list[np.ndarray] = []
        self.velocities: list[np.ndarray] = []

    def arm_q_rad(self):
        return self.q.copy()

    def tcp_position_world(self):
        return self.kin.fk(self.q)[0][0]

    def command_arm(self, q_rad, qd_rad_s):
        self.q = np.asarray(q_rad, dtype=np.float64).copy()
        self.commands.append(self.q)
        self.velocities.append(np.asarray(qd_rad_s, dtype=np.float64).copy())

    def command_gripper(self, closed):
        self.closed = closed

    def gripper_closure(self):
        return 1.0 if self.closed else 0.0

    def step(self, n=1):
        self.sim_time_s += n * self.dt_s


@pytest.fixture
def fake_arm(kin) -> FakeArm:
    return FakeArm(kin)


SMALL = ["--scene.num_objects=2", "--interactions=2", "--seed=3", "--policy.random.pick=depth"]
"""Small rounds (2 objects, 2 interactions) keep dataset tests fast."""


def run_generate(out: Path, *flags: str) -> int:
    from grasp_mars.cli import generate as gen

    return gen.main([f"--output_dir={out}", *SMALL, *flags])


def train_tiny_mars(encoded: Path, out: Path, *flags: str, steps: int = 50) -> Path:
    """A small MARS model (32 wide, ``steps`` steps of 8) on ``encoded``, with ``flags``."""
    from grasp_mars.cli import train as train_cli

    args = ["--policy.type=mars", "--policy.hidden_dim=32", f"--dataset.root={encoded}"]
    args += [f"--output_dir={out}", f"--steps={steps}", "--batch_size=8", "--log_every=25"]
    assert train_cli.main([*args, *flags]) == 0
    return out


def kill_9_after_the_first_round(out: Path, *flags: str) -> Path:
    """Run grasp-mars-generate (SMALL, 3 rounds, ``flags``) in a process and SIGKILL it as soon
    as its first round is finished, whichever round that is (with 2 workers round 0 may finish
    last, and a driver killed then is past its rounds, in the merge); returns that shard."""
    import signal
    import subprocess
    import sys
    import time

    cmd = [sys.executable, "-m", "grasp_mars.cli.generate", f"--output_dir={out}", *SMALL]
    proc = subprocess.Popen(
        [*cmd, "--rounds=3", *flags], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL
    )
    rounds = out / "rounds"

    def finished() -> list[Path]:  # renamed shards only, not the .tmp-... ones being written
        return sorted(p for p in rounds.glob("round_*") if ".tmp" not in p.name)

    deadline = time.time() + 120
    while not finished() and time.time() < deadline and proc.poll() is None:
        time.sleep(0.05)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    assert finished(), "the run died before finishing a round"
    first = finished()[0]
    assert not (out / "meta").exists()  # killed before the merge
    return first


@pytest.fixture(autouse=True, scope="session")
def offline_cache(tmp_path_factory):
    """datasets' Arrow cache in a temp dir (offline: grasp_mars/__init__.py)."""
    os.environ["HF_DATASETS_CACHE"] = str(tmp_path_factory.mktemp("hf_cache"))


@pytest.fixture(scope="session")
def reference(tmp_path_factory) -> Path:
    """A 3-round dataset recorded with one worker, uninterrupted (read-only for tests)."""
    out = tmp_path_factory.mktemp("gen") / "ref"
    assert run_generate(out, "--rounds=3") == 0
    return out


@pytest.fixture(scope="session")
def encoded_reference(reference, tmp_path_factory) -> Path:
    """``reference`` with ``observation.environment_state`` (the embedding) from a random-weights
    encoder (read-only)."""
    from grasp_mars.cli import encode as encode_cli
    from grasp_mars.perception.encoder import DepthEncoder, EncoderConfig

    root = tmp_path_factory.mktemp("encoded")
    torch.manual_seed(0)
    enc = DepthEncoder(EncoderConfig(subtract_background=False))
    enc.save_pretrained(root / "encoder")
    out = root / "ref_encoded"
    args = [
        f"--dataset.root={reference}",
        f"--encoder.path={root / 'encoder'}",
        f"--output_dir={out}",
    ]
    assert encode_cli.main(args) == 0
    return out
