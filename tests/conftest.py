"""Shared fixtures: one kinematics model per session, and a fake arm for executor tests."""

from __future__ import annotations

import numpy as np
import pytest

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

    def arm_q_rad(self):
        return self.q.copy()

    def tcp_position_world(self):
        return self.kin.fk(self.q)[0][0]

    def command_arm(self, q_rad, qd_rad_s):
        self.q = np.asarray(q_rad, dtype=np.float64).copy()
        self.commands.append(self.q)

    def command_gripper(self, closed):
        self.closed = closed

    def gripper_closure(self):
        return 1.0 if self.closed else 0.0

    def step(self, n=1):
        self.sim_time_s += n * self.dt_s


@pytest.fixture
def fake_arm(kin) -> FakeArm:
    return FakeArm(kin)
