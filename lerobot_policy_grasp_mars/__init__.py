"""grasp_mars as a lerobot plugin: lerobot 0.4.4's commands import every installed distribution
whose name starts with ``lerobot_policy_`` (``lerobot-train`` and ``lerobot-eval`` do it before
they read their flags), and this project installs as ``lerobot_policy_grasp_mars``.

Importing it registers, and changes nothing else of lerobot:

* every grasp_mars policy type for ``--policy.type`` and ``--policy.path`` (``mars``,
  ``mars_td3bc``, ``td3bc``, ``multistep_td3bc``, ``dense_td3bc``, ``frameskip_td3bc``); lerobot
  finds each class (``modeling_*``) and its processors (``processor_*``) by its naming rule;
* the environment ``--env.type=grasp_cell`` (the gymnasium id ``grasp_mars/GraspCell-v0`` is
  registered when lerobot builds it, :mod:`grasp_mars.envs`).

The code lives in :mod:`grasp_mars`; see docs/lerobot.md.
"""

from grasp_mars.policies.factory import register_configs

register_configs()

from grasp_mars.envs.configuration_grasp_cell import GraspCellEnvConfig  # noqa: E402, F401

__all__ = ["GraspCellEnvConfig"]
