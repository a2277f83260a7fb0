"""The one table of policy types and the one place that builds a policy.

Every ``--policy.type`` (and every type a ``--policy.path`` folder can hold) is a row of
:data:`POLICY_TYPES`: the scripted policies, grasp_mars's learned models and lerobot's own
chunking policies alike. :func:`get_policy_class` names each type's class once and imports it
on first use, as lerobot's ``get_policy_class`` does (the scripted policies need no torch
model); every list of types (what ``grasp-mars-train`` trains, the paper's baselines, what a
folder may hold) is derived from the table. :func:`make_policy` turns a :class:`PolicySpec`
into the round loop's :class:`~grasp_mars.rollout.loop.Policy`.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from grasp_mars.io import UserError
from grasp_mars.policies.scripted import OracleConfig, RandomConfig

SCRIPTED, LEARNED, LEROBOT = "scripted", "learned", "lerobot"


@dataclass(frozen=True)
class PolicyType:
    family: str
    """scripted (built from its config) | learned (a grasp_mars folder: grasp-mars-train) |
    lerobot (a lerobot-train pretrained_model folder)."""
    acts: bool = True
    """The evaluator can run it (MARS alone is an action decoder, not a policy)."""
    baseline: bool = False
    """One of the paper's TD3-BC baselines (trained next to mars_td3bc in demo and reproduce)."""


POLICY_TYPES: dict[str, PolicyType] = {
    "oracle": PolicyType(SCRIPTED),
    "random": PolicyType(SCRIPTED),
    "heightmap_oracle": PolicyType(SCRIPTED),
    "mars": PolicyType(LEARNED, acts=False),
    "mars_td3bc": PolicyType(LEARNED),
    "td3bc": PolicyType(LEARNED, baseline=True),
    "multistep_td3bc": PolicyType(LEARNED, baseline=True),
    "dense_td3bc": PolicyType(LEARNED, baseline=True),
    "frameskip_td3bc": PolicyType(LEARNED, baseline=True),
    "act": PolicyType(LEROBOT),
    "diffusion": PolicyType(LEROBOT),
}

SCRIPTED_TYPES = tuple(k for k, t in POLICY_TYPES.items() if t.family == SCRIPTED)
TRAINABLE = tuple(k for k, t in POLICY_TYPES.items() if t.family == LEARNED)
"""What ``grasp-mars-train --policy.type`` trains."""
TD3BC_TYPES = tuple(k for k in TRAINABLE if k != "mars")
BASELINES = tuple(k for k, t in POLICY_TYPES.items() if t.baseline)
LEROBOT_TYPES = tuple(k for k, t in POLICY_TYPES.items() if t.family == LEROBOT)
SELECTION_FLAGS = (
    "candidates",
    "map_proposals",
    "refine_iters",
    "flip_average",
    "rank_heads",
    "failure_memory",
    "grasp_map_yaw_bins",
)
"""Acting settings of a sequence-policy folder (mars_td3bc, multistep_td3bc) that
``--policy.*`` overrides."""


def get_policy_class(kind: str) -> type:
    """The class of policy type ``kind``, imported here on first use: the scripted policy
    itself, or the lerobot ``PreTrainedPolicy`` a folder of that type loads as."""
    if kind not in POLICY_TYPES:
        raise UserError(f"policy type {kind!r} is not one of {', '.join(POLICY_TYPES)}")
    if kind == "oracle":
        from grasp_mars.policies.scripted import OraclePolicy

        return OraclePolicy
    if kind == "random":
        from grasp_mars.policies.scripted import RandomPolicy

        return RandomPolicy
    if kind == "heightmap_oracle":
        from grasp_mars.policies.heightmap_oracle import HeightmapOraclePolicy

        return HeightmapOraclePolicy
    if kind == "mars":
        from grasp_mars.policies.mars.modeling_mars import MarsPolicy

        return MarsPolicy
    if kind in TD3BC_TYPES:
        from grasp_mars.policies.td3bc.modeling_td3bc import POLICY_CLASSES

        return POLICY_CLASSES[kind]
    from lerobot.policies.factory import get_policy_class as lerobot_policy_class

    return lerobot_policy_class(kind)


def register_configs() -> None:
    """Import every grasp_mars config module, so ``--policy.type=...`` knows every learned
    type (draccus reads the registered subclasses)."""
    import grasp_mars.policies.mars.configuration_mars  # noqa: F401
    import grasp_mars.policies.td3bc.configuration_td3bc  # noqa: F401


def load_pretrained(path):
    """The model of any grasp_mars pretrained folder (MARS or a TD3-BC policy), strictly
    checked; ValueError for a folder of another kind."""
    from grasp_mars.policies.base import policy_type_of

    kind = policy_type_of(path)
    if kind not in POLICY_TYPES or POLICY_TYPES[kind].family != LEARNED:
        raise ValueError(f"{path} holds a {kind!r} policy, which grasp_mars cannot run")
    register_configs()
    return get_policy_class(kind).from_pretrained(path)


@dataclass
class PolicySpec:
    """Which policy acts. type: oracle (privileged scripted ceiling) | random (floor) |
    heightmap_oracle (the oracle's rule on the heightmap, no privileged state)."""

    type: str = "oracle"
    """oracle | random | heightmap_oracle (ignored when path is given; an evaluation records
    there the type the folder held)."""
    path: str | None = None
    """A trained policy folder, evaluated instead of type, from grasp-mars-train (e.g.
    --policy.type=mars_td3bc) or a lerobot-train pretrained_model of ACT or Diffusion Policy
    trained on a grasp-mars-export-lerobot dataset."""
    candidates: int | None = None
    """With path to a mars_td3bc or multistep_td3bc folder, override its candidates (proposals
    the critic ranks against the actor's action, 0 = the actor's alone); default the folder's
    own."""
    map_proposals: int | None = None
    """With path to a sequence-policy folder with the fcn grasp-map critic, override its
    map_proposals (the value maps' best grasps as candidates, each the scripted grasp sequence
    to it in the policy's action space); default the folder's own."""
    refine_iters: int | None = None
    """With path to a sequence-policy folder, override its refine_iters (cross-entropy rounds
    over the critic after the candidates); default the folder's own."""
    flip_average: bool | None = None
    """With path to a sequence-policy folder with a crop grasp-map critic, override its
    flip_average (rank candidates by each crop's value averaged over its four mirror
    images)."""
    rank_heads: int | None = None
    """With path to a sequence-policy folder, override its rank_heads (how many critic heads
    rank the candidates by their min, 0 for all, 1 for Q1 alone); default the folder's own."""
    failure_memory: bool | None = None
    """With path to a sequence-policy folder, override its failure_memory (rank the
    candidates that grasp near a failed grasp of the round behind the others); default the
    folder's own."""
    grasp_map_yaw_bins: int | None = None
    """With path to a sequence-policy folder with the fcn grasp-map critic, override the yaw bins
    its value maps are computed over at each decision (training reads crops at any yaw, so the
    bins are an acting setting; fewer are faster, read between bins linearly); default the
    folder's own."""
    execution: str | None = None
    """With path to a grasp_mars folder, how its sequences meet the next observation (by
    default the folder's own, replace for a folder that records none). replace
    (the paper's rule, the new sequence replaces what is left of the old one) | follow (each
    decided sequence runs to its end across observations, as the scripted policies' plans do;
    the next one is decided, from where the queue ends, when what is left is shorter than a
    sequence and no longer closes or opens the gripper). The same under the fixed protocol,
    where every sequence runs whole."""
    oracle: OracleConfig = field(default_factory=OracleConfig)
    random: RandomConfig = field(default_factory=RandomConfig)

    def overrides(self) -> dict:
        """The acting settings this spec overrides in a folder's config."""
        return {k: getattr(self, k) for k in SELECTION_FLAGS if getattr(self, k) is not None}


def make_policy(spec: PolicySpec):
    """The round loop's policy for ``spec``; ValueError for an unknown type, an unusable folder
    or a setting the policy does not have."""
    if spec.path:
        from grasp_mars.policies.base import policy_type_of

        kind = policy_type_of(spec.path)
        if kind in LEROBOT_TYPES:
            from grasp_mars.policies.lerobot_chunk import LerobotChunkPolicy

            if spec.execution not in (None, "replace"):
                raise ValueError("policy.execution applies to grasp_mars folders, not lerobot's")
            if spec.overrides():
                flag = next(iter(spec.overrides()))
                raise ValueError(
                    f"policy.{flag} applies to grasp_mars sequence-policy folders, not lerobot's"
                )
            return LerobotChunkPolicy(spec.path)
        from grasp_mars.policies.learned import LearnedPolicy

        return LearnedPolicy(load_pretrained(spec.path), spec.execution, **spec.overrides())
    if spec.execution not in (None, "replace"):
        raise ValueError("policy.execution needs --policy.path (the scripted policies follow)")
    if spec.overrides():
        flag = next(iter(spec.overrides()))
        raise ValueError(
            f"policy.{flag} needs --policy.path to a mars_td3bc or multistep_td3bc folder"
        )
    if spec.type not in SCRIPTED_TYPES:
        raise ValueError(f"policy.type must be one of {SCRIPTED_TYPES}, got {spec.type!r}")
    cls = get_policy_class(spec.type)
    if spec.type == "random":
        return cls(spec.random)
    return cls(spec.oracle)
