"""The TD3-BC family: td3bc, dense_td3bc, frameskip_td3bc, multistep_td3bc, mars_td3bc."""

from grasp_mars.policies.td3bc.configuration_td3bc import (
    DenseTD3BCConfig,
    FrameskipTD3BCConfig,
    MarsTD3BCConfig,
    MultistepTD3BCConfig,
    TD3BCConfig,
)
from grasp_mars.policies.td3bc.modeling_td3bc import TD3BCPolicy

__all__ = [
    "DenseTD3BCConfig",
    "FrameskipTD3BCConfig",
    "MarsTD3BCConfig",
    "MultistepTD3BCConfig",
    "TD3BCConfig",
    "TD3BCPolicy",
]
