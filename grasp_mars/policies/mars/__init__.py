"""MARS, the multi-step action VAE (``--policy.type=mars``)."""

from grasp_mars.policies.mars.configuration_mars import MarsConfig
from grasp_mars.policies.mars.modeling_mars import MarsPolicy, kl_divergence, transition_scale

__all__ = ["MarsConfig", "MarsPolicy", "kl_divergence", "transition_scale"]
