"""``--env.type=grasp_cell``: the grasping cell as a lerobot environment (lerobot-eval,
lerobot-train's evaluation), the fields of :class:`GraspCellSettings` as ``--env.*`` flags."""

from __future__ import annotations

from dataclasses import dataclass, field, fields

import numpy as np
from lerobot.configs.types import FeatureType, PolicyFeature
from lerobot.envs.configs import EnvConfig

from grasp_mars.constants import ACTION_DIM, HORIZON, ROBOT_STATE_DIM
from grasp_mars.envs.grasp_cell import CONTEXT_DIM, GYM_ID, GraspCellSettings

ENV_TYPE = "grasp_cell"


@EnvConfig.register_subclass(ENV_TYPE)
@dataclass
class GraspCellEnvConfig(GraspCellSettings, EnvConfig):
    """The grasping cell, one grasp round per episode (grasp_mars.envs.grasp_cell)."""

    task: str | None = "GraspCell-v0"
    """The gymnasium task, GraspCell-v0 (the only one)."""
    fps: int = 4
    """Frames per second of lerobot-eval's videos (one frame per step)."""
    features: dict[str, PolicyFeature] = field(default_factory=dict)
    """What the environment gives and takes, set from mode, image and camera (lerobot
    bookkeeping)."""
    features_map: dict[str, str] = field(default_factory=dict)
    """Each environment key's lerobot feature name, set from mode and image (lerobot
    bookkeeping)."""
    max_parallel_tasks: int = 1
    """Tasks lerobot-eval runs at once (one task here)."""
    disable_env_checker: bool = True
    """Skip gymnasium's environment checker when lerobot builds the environment."""

    def __post_init__(self) -> None:
        self.validate()
        h, w = self.camera.height, self.camera.width
        if self.mode == "sequence":
            self.features = {
                "action": PolicyFeature(FeatureType.ACTION, (HORIZON * ACTION_DIM,)),
                "pixels/depth": PolicyFeature(FeatureType.VISUAL, (h, w, 3)),
                "pixels/depth_m": PolicyFeature(FeatureType.VISUAL, (h, w, 4)),
                "agent_pos": PolicyFeature(FeatureType.STATE, (ROBOT_STATE_DIM,)),
                "environment_state": PolicyFeature(FeatureType.ENV, (CONTEXT_DIM,)),
            }
            self.features_map = {
                "action": "action",
                "pixels/depth": "observation.images.depth",
                "pixels/depth_m": "observation.images.depth_m",
                "agent_pos": "observation.state",
                "environment_state": "observation.environment_state",
            }
        else:
            from grasp_mars.data.lerobot_format import observation_image

            shape = observation_image(self.image, np.ones((h, w), np.float32)).shape
            self.features = {
                "action": PolicyFeature(FeatureType.ACTION, (ACTION_DIM,)),
                f"pixels/{self.image}": PolicyFeature(FeatureType.VISUAL, shape),
                "agent_pos": PolicyFeature(FeatureType.STATE, (ROBOT_STATE_DIM,)),
            }
            self.features_map = {
                "action": "action",
                f"pixels/{self.image}": f"observation.images.{self.image}",
                "agent_pos": "observation.state",
            }

    @property
    def package_name(self) -> str:
        return "grasp_mars.envs"

    @property
    def gym_id(self) -> str:
        return GYM_ID

    @property
    def gym_kwargs(self) -> dict:
        settings = GraspCellSettings(
            **{f.name: getattr(self, f.name) for f in fields(GraspCellSettings)}
        )
        return {"settings": settings, "max_episode_steps": settings.max_episode_steps()}
