"""The grasping cell as a gymnasium environment (:mod:`grasp_mars.envs.grasp_cell`) and its
lerobot ``EnvConfig`` (``--env.type=grasp_cell``, :mod:`grasp_mars.envs.configuration_grasp_cell`).

Importing this package registers the gymnasium id ``grasp_mars/GraspCell-v0`` (what lerobot's
``make_env`` builds) and the ``grasp_cell`` environment type; nothing else of lerobot changes.
"""

from __future__ import annotations

import gymnasium as gym

from grasp_mars.envs.configuration_grasp_cell import GraspCellEnvConfig  # noqa: F401 (registers)
from grasp_mars.envs.grasp_cell import GYM_ID

if GYM_ID not in gym.registry:
    gym.register(id=GYM_ID, entry_point="grasp_mars.envs.grasp_cell:GraspCellEnv")
