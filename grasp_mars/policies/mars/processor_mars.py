"""``make_mars_pre_post_processors``: what lerobot's commands build for ``--policy.type=mars``
(:mod:`grasp_mars.policies.processors`)."""

from __future__ import annotations

from grasp_mars.policies.processors import make_pre_post_processors


def make_mars_pre_post_processors(config, dataset_stats=None):
    return make_pre_post_processors(config, dataset_stats)
