"""Build a policy from its config: the one place that maps ``--policy.type`` to a class."""

from __future__ import annotations

from dataclasses import dataclass, field

from grasp_mars.policies.scripted import OracleConfig, OraclePolicy, RandomConfig, RandomPolicy

POLICY_TYPES = ("oracle", "random")


@dataclass
class PolicySpec:
    """Which policy acts. type: oracle (privileged scripted ceiling) | random (floor)."""

    type: str = "oracle"
    """oracle | random (ignored when path is given)."""
    path: str | None = None
    """A trained policy folder, evaluated instead of type, from grasp-mars-train (e.g.
    --policy.type=mars_td3bc) or a lerobot-train pretrained_model of ACT or Diffusion Policy
    trained on a grasp-mars-export-lerobot dataset."""
    candidates: int | None = None
    """With path to a mars_td3bc folder, override its candidates (prior latents the critic
    ranks against the actor's, 0 = the actor's alone); default the folder's own."""
    refine_iters: int | None = None
    """With path to a mars_td3bc folder, override its refine_iters (cross-entropy rounds over
    the critic after the candidates); default the folder's own."""
    flip_average: bool | None = None
    """With path to a mars_td3bc folder with a grasp-map critic, override its flip_average
    (rank candidates by each crop's value averaged over its four mirror images)."""
    oracle: OracleConfig = field(default_factory=OracleConfig)
    random: RandomConfig = field(default_factory=RandomConfig)


def make_policy(spec: PolicySpec):
    """Raises ValueError for an unknown type or an unusable folder."""
    if spec.path:
        from grasp_mars.policies.base import policy_type_of
        from grasp_mars.policies.learned import LearnedPolicy
        from grasp_mars.policies.lerobot_chunk import LEROBOT_TYPES, LerobotChunkPolicy

        if policy_type_of(spec.path) in LEROBOT_TYPES:
            for flag in ("candidates", "refine_iters", "flip_average"):
                if getattr(spec, flag) is not None:
                    raise ValueError(f"policy.{flag} applies to mars_td3bc folders, not lerobot's")
            return LerobotChunkPolicy(spec.path)

        return LearnedPolicy(
            spec.path,
            candidates=spec.candidates,
            refine_iters=spec.refine_iters,
            flip_average=spec.flip_average,
        )
    for flag in ("candidates", "refine_iters", "flip_average"):
        if getattr(spec, flag) is not None:
            raise ValueError(f"policy.{flag} needs --policy.path to a mars_td3bc folder")
    if spec.type == "oracle":
        return OraclePolicy(spec.oracle)
    if spec.type == "random":
        return RandomPolicy(spec.random)
    raise ValueError(f"policy.type must be one of {POLICY_TYPES}, got {spec.type!r}")
