"""``make_<type>_pre_post_processors`` for the TD3-BC family: what lerobot's commands build for
``--policy.type=td3bc``, ``dense_td3bc``, ``frameskip_td3bc``, ``multistep_td3bc`` and
``mars_td3bc`` (:mod:`grasp_mars.policies.processors`)."""

from __future__ import annotations

from grasp_mars.policies.processors import make_pre_post_processors


def make_td3bc_pre_post_processors(config, dataset_stats=None):
    return make_pre_post_processors(config, dataset_stats)


make_dense_td3bc_pre_post_processors = make_td3bc_pre_post_processors
make_frameskip_td3bc_pre_post_processors = make_td3bc_pre_post_processors
make_multistep_td3bc_pre_post_processors = make_td3bc_pre_post_processors
make_mars_td3bc_pre_post_processors = make_td3bc_pre_post_processors
