"""A thin wrapper over one PyBullet DIRECT client: time step, solver, sim clock, physics timing.

Nothing in ``sim/`` imports torch.
"""

from __future__ import annotations

import pybullet
import pybullet_data
from pybullet_utils import bullet_client

from grasp_mars.constants import SIM_DT_S, SOLVER_ITERATIONS
from grasp_mars.timing import Timers


class World:
    """One physics client. ``sim_time_s`` counts every step taken since the last reset."""

    def __init__(self, dt_s: float = SIM_DT_S, timers: Timers | None = None):
        self.p = bullet_client.BulletClient(connection_mode=pybullet.DIRECT)
        self.dt_s = dt_s
        self.timers = timers or Timers()
        self.sim_time_s = 0.0
        self.steps = 0
        self.reset()

    def reset(self) -> None:
        """Empty the world. Reloading everything each round keeps memory flat (REFERENCE.md)."""
        p = self.p
        p.resetSimulation()
        p.setAdditionalSearchPath(pybullet_data.getDataPath())
        p.setGravity(0.0, 0.0, -9.81)
        p.setTimeStep(self.dt_s)
        p.setPhysicsEngineParameter(numSolverIterations=SOLVER_ITERATIONS)
        self.sim_time_s = 0.0
        self.steps = 0

    def step(self, n: int = 1) -> None:
        with self.timers("physics"):
            for _ in range(n):
                self.p.stepSimulation()
        self.steps += n
        self.sim_time_s += n * self.dt_s

    def close(self) -> None:
        try:
            self.p.disconnect()
        except pybullet.error:
            pass
