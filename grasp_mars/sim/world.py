"""A thin wrapper over one PyBullet DIRECT client: time step, solver, sim clock, physics timing.

Nothing in ``sim/`` imports torch. PyBullet's C code prints ``pybullet build time: ...`` when
imported and ``argv[0]=`` when a client connects, straight to the process's standard streams,
where they cut into the progress bars of every worker; both are silenced (:func:`quiet_stdout`).
"""

from __future__ import annotations

import contextlib
import ctypes
import os
import sys

from grasp_mars.constants import SIM_DT_S, SOLVER_ITERATIONS
from grasp_mars.timing import Timers


@contextlib.contextmanager
def quiet_stdout():
    """File descriptors 1 and 2 to /dev/null for the block, C's buffered output flushed before
    they are restored (what a C library prints does not go through ``sys.stdout``); Python
    exceptions still propagate."""
    sys.stdout.flush()
    sys.stderr.flush()
    libc = ctypes.CDLL(None)
    saved = [os.dup(1), os.dup(2)]
    try:
        with open(os.devnull, "w") as null:
            os.dup2(null.fileno(), 1)
            os.dup2(null.fileno(), 2)
            try:
                yield
            finally:
                libc.fflush(None)
                os.dup2(saved[0], 1)
                os.dup2(saved[1], 2)
    finally:
        for fd in saved:
            os.close(fd)


with quiet_stdout():
    import pybullet
import pybullet_data  # noqa: E402
from pybullet_utils import bullet_client  # noqa: E402


class World:
    """One physics client. ``sim_time_s`` counts every step taken since the last reset."""

    def __init__(self, dt_s: float = SIM_DT_S, timers: Timers | None = None):
        with quiet_stdout():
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
