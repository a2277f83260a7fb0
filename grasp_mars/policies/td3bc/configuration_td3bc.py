"""Configurations of the TD3-BC family: one code path, five policies (the MARS paper's section
5.2), which differ in their action head (:mod:`grasp_mars.policies.td3bc.heads`), their
transitions and, for dense_td3bc, how often they observe.

* ``td3bc``: one 3-d target per observation, trained on single-step (frame) transitions;
  executed as: move there and hold still for the rest of the interval (the abrupt stop).
* ``dense_td3bc``: the same, but observed every 3 s of sim time at evaluation (extra camera).
* ``frameskip_td3bc``: one 3-d target per interaction (interaction transitions), repeated
  over the interval.
* ``multistep_td3bc``: the 16 x 3 sequence (48-d) per interaction.
* ``mars_td3bc``: (z, v) in a trained MARS latent space per interaction, decoded by MARS.

An interaction transition is s at a fresh observation, the executed sequence's summed reward,
s' at the next fresh observation, done at the round's end. A frame transition is one executed
waypoint: the state before it, its action and reward, the state before the next waypoint (every
frame of our datasets carries a rendered and encoded state).
"""

from __future__ import annotations

from dataclasses import dataclass, field

from grasp_mars.constants import ACTION_DIM, FIXED_WRIST_ACTION_DIM, HAND_DIM, HORIZON
from grasp_mars.policies.base import GraspMarsPolicyConfig, register_policy
from grasp_mars.policies.td3bc.heads import ActionHead, LatentHead, SequenceHead, SingleHead

EXECUTIONS = ("replace", "follow")
"""How a learned policy's decided sequences meet the next observation (``execution``)."""

GRASP_MAP_GLOBAL = ("state_action", "state", "none")
"""What the grasp-map critic's global term may read (``grasp_map_global``)."""

GRASP_MAP_NETS = ("fcn", "crop")
"""The grasp-map critic's local networks (``grasp_map_net``)."""
MAX_YAW_BINS = 72
"""At most this many yaw bins (every 2.5 degrees): each is one pass of the map's network."""


@dataclass(frozen=True)
class Selection:
    """How a policy picks its action at a decision (:attr:`TD3BCConfig.selection`): the
    actor's alone (every field 0), or ranked by the critic among candidates (the sequence
    policies' fields, :class:`SelectionConfig`)."""

    candidates: int = 0
    refine_iters: int = 0
    map_proposals: int = 0
    failure_memory: bool = False
    refine_elites: int = 8
    rank_heads: int = 0
    flip_average: bool = False

    @property
    def draws(self) -> bool:
        """Whether a decision draws random numbers (prior candidates or refinement draws)."""
        return self.candidates > 0 or self.map_proposals > 0


@register_policy("td3bc")
@dataclass
class TD3BCConfig(GraspMarsPolicyConfig):
    """Vanilla TD3-BC: one hand target per observation, trained on single-step transitions."""

    state_dim: int = 512
    """Size of observation.environment_state (the depth encoder's output)."""
    robot_state: bool = False
    """Also read observation.state, the robot's own state (hand x, y, z, its yaw when the
    waypoints carry one, and the gripper's width), appended to the embedding: what a policy
    needs under intermittent control, where an observation may come mid-carry. A mars_td3bc
    policy needs a MARS model trained with the same setting."""
    gripper: bool = False
    """Output the gripper command with every waypoint (> 0 closed), so a sequence may close or
    open at any index; false follows the 4-phase commands (close after waypoint 7, open after
    15) at yaw 0. A mars_td3bc policy takes it from its MARS model (action_dim 4 or 5 is
    true)."""
    yaw: bool = True
    """With gripper, also output the hand's yaw with every waypoint (x, y, z, yaw, gripper) and
    read it in the robot's state; false is the paper's fixed wrist (x, y, z, gripper, executed
    at yaw 0). A mars_td3bc policy takes it from its MARS model (action_dim 5 is true)."""
    segments: str = "interaction"
    """Interaction transitions only. What one transition is, interaction (from one observation
    to the next, the paper's) | plan (each 16-waypoint plan of the recording policy from the
    frame where it starts to the frame where the next one starts, across the observations in
    between: the decisions of a policy acting with --policy.execution=follow; the same as
    interaction under the fixed protocol)."""
    hold_return: bool = False
    """A transition whose next observation finds the gripper's command closed (a grasp that the
    next observation cut before it opened) also takes the recorded rewards that follow, until the
    command opens: its grasp's outcome, when the lift and the carry to the box fall into later
    interactions. The data's own continuation, no bootstrap through the actor (bootstrapping
    there with gamma 1 diverged: the policy's Q rose past 200 in 3000 steps)."""
    execution: str = "replace"
    """Acting only. How a decided sequence meets the next observation, replace (the paper's
    rule: every observation decides a new sequence, which replaces what is left of the old
    one) | follow (each decided sequence runs to its end across observations; the next one is
    decided from where the queue ends; policies.learned). The same under the fixed protocol.
    grasp-mars-eval --policy.execution overrides it for a trained folder."""
    hidden_dims: list[int] = field(default_factory=lambda: [256, 256])
    """Hidden layers of the actor and of each critic (sfujim's 256-256)."""
    actor_lr: float = 1e-4
    """Actor learning rate (App. B)."""
    critic_lr: float = 3e-4
    """Critic learning rate (App. B)."""
    discount: float = 0.99
    """gamma, per transition."""
    tau: float = 0.005
    """Polyak averaging rate of the target networks."""
    policy_noise: float = 0.2
    """Std of the target policy smoothing noise."""
    noise_clip: float = 0.5
    """Clip of the target policy smoothing noise."""
    policy_freq: int = 2
    """Critic updates per actor (and target) update."""
    alpha: float = 2.5
    """TD3+BC's alpha, lambda = alpha / mean abs Q (0 = pure behaviour cloning)."""
    state_eps: float = 1e-3
    """Added to the state std when normalising (TD3+BC's 1e-3)."""
    grasp_features: bool = False
    """Sequence and latent heads only. The critic also sees the encoder's feature map around
    the action's grasp point (waypoint 7 projected into the depth image, window x window
    cells), so the value of a grasp can depend on what lies under it."""
    grasp_window: int = 3
    """Cells per side of that window (odd)."""
    grasp_map: bool = False
    """Sequence and latent heads only. The critic reads a top-down heightmap of the scene
    (reprojected from the depth image) in a crop around the action's grasp point with a small
    CNN, plus sfujim's MLP over the state and the action (grasp_map.py)."""
    grasp_map_cells: int = 48
    """Heightmap cells per side over the 30 cm workspace (48 = 6.25 mm cells)."""
    grasp_map_crop: int = 17
    """Cells per side of the crop the critic reads (odd; 17 = 10.6 cm at 48 cells)."""
    grasp_map_global: str = "state_action"
    """What the grasp-map critic's global term reads, state_action (sfujim's MLP over the
    state and the action) | state (an MLP over the state alone, a per-scene baseline, so that
    only the crop at the grasp point and its height tell actions apart) | none."""
    grasp_map_heads: int = 2
    """Value heads of the grasp-map critic (each a crop CNN and a global MLP); every head is
    fitted to the same target, whose next-state value, and the candidates' score, is the min
    over all of them (2 = sfujim's twins; more = a more pessimistic min, as in SAC-N)."""
    grasp_map_net: str = "fcn"
    """The grasp-map critic's local term, fcn (a fully convolutional net over the heightmap
    turned to the grasp's yaw, trained on 21-cell crops around the grasp point; when acting it
    runs once per observation, a value map per yaw bin, and every candidate is read from it) |
    crop (a CNN over an unturned crop of grasp_map_crop cells, flattened, blind to the yaw; the
    critic of the policies trained before the wrist turned)."""
    grasp_map_executed: bool = True
    """Interaction transitions with grasp_map only. Fit the critic's value of each recorded
    action at the grasp its sequence executed (where the recorded gripper first closed), not
    at the grasp the action decodes to (a MARS latent's decoding may put it centimetres away,
    with another's outcome); the actor's gradient and the candidates read the decoded grasp."""
    grasp_map_channels: int = 16
    """Channels of the fcn's trunk (its four 3x3 convolutions). The trunk is most of a
    decision's time (it runs over every yaw bin), about in proportion to the square of this."""
    grasp_map_yaw_bins: int = 12
    """Acting only, fcn. Yaw bins of the value map over the half turn (12 = every 15 degrees);
    a candidate's value interpolates between its two nearest bins."""
    horizon: int = HORIZON
    """Waypoints of the executed sequence (c)."""
    encoder_path: str | None = None
    """The depth encoder folder that made the dataset's observation.environment_state (copied
    into the policy). grasp-mars-train takes it from the encoded dataset; under lerobot-train
    the default is the one the dataset (or its chunk view's source) names."""

    def get_optimizer_preset(self):
        """lerobot-train's optimiser: Adam over the actor at actor_lr (the critic has its own,
        stepped inside forward)."""
        from lerobot.optim.optimizers import AdamConfig

        return AdamConfig(lr=self.actor_lr, grad_clip_norm=0.0)

    @property
    def selection(self) -> Selection:
        """How it picks its action: the actor's alone (the sequence policies override it)."""
        return Selection()

    @property
    def input_dim(self) -> int:
        """Width of the actor's state: the embedding, and the robot's state if read."""
        from grasp_mars.control.action_space import state_columns

        return self.state_dim + (len(state_columns(self.reads_yaw)) if self.robot_state else 0)

    @property
    def waypoint_dim(self) -> int:
        """Dimensions of one waypoint of the policy's output: 5 with the gripper and the yaw, 4
        with the gripper alone (a fixed wrist), else 3."""
        if not self.gripper:
            return HAND_DIM
        return ACTION_DIM if self.yaw else FIXED_WRIST_ACTION_DIM

    @property
    def reads_yaw(self) -> bool:
        """Its waypoints carry the yaw, and its robot state reads the hand's."""
        return self.waypoint_dim == ACTION_DIM

    # what distinguishes the five policies (fixed per type, not flags)
    @property
    def action_head(self) -> type[ActionHead]:
        """What the actor outputs: a 3-d target, the 48-d sequence, or MARS's (z, v)."""
        return SingleHead

    @property
    def transition(self) -> str:
        """frame | interaction."""
        return "frame"

    @property
    def dense_every_waypoints(self) -> int | None:
        """Waypoints between observations at evaluation (None = the protocol's interval)."""
        return None

    def __post_init__(self) -> None:
        super().__post_init__()
        self.validate()

    def validate(self) -> None:
        if not self.hidden_dims or min(self.hidden_dims) < 1:
            raise ValueError("policy.hidden_dims must be positive")
        for flag in ("grasp_features", "grasp_map"):
            if getattr(self, flag) and not self.action_head.whole_sequence:
                raise ValueError(f"policy.{flag} needs a sequence (multistep or MARS) policy")
        if self.grasp_features and self.robot_state:
            raise ValueError(
                "policy.grasp_features reads the encoder's feature map alone: "
                "it does not take policy.robot_state"
            )
        if self.grasp_features and self.grasp_map:
            raise ValueError("policy.grasp_features and policy.grasp_map are two critics: pick one")
        if self.grasp_map_heads < 2:
            raise ValueError(f"policy.grasp_map_heads must be >= 2, got {self.grasp_map_heads}")
        if self.grasp_map_cells < 4:
            raise ValueError(f"policy.grasp_map_cells must be >= 4, got {self.grasp_map_cells}")
        if self.grasp_map_crop < 1 or self.grasp_map_crop % 2 == 0:
            raise ValueError(
                f"policy.grasp_map_crop must be odd and >= 1, got {self.grasp_map_crop}"
            )
        if self.grasp_map_net not in GRASP_MAP_NETS:
            raise ValueError(
                f"policy.grasp_map_net must be one of {list(GRASP_MAP_NETS)}, "
                f"got {self.grasp_map_net!r}"
            )
        if not 1 <= self.grasp_map_channels <= 256:
            raise ValueError(
                f"policy.grasp_map_channels must be in 1..256, got {self.grasp_map_channels}"
            )
        if not 1 <= self.grasp_map_yaw_bins <= MAX_YAW_BINS:
            raise ValueError(
                f"policy.grasp_map_yaw_bins must be in 1..{MAX_YAW_BINS}, "
                f"got {self.grasp_map_yaw_bins}"
            )
        if self.grasp_map_global not in GRASP_MAP_GLOBAL:
            raise ValueError(
                f"policy.grasp_map_global must be one of {list(GRASP_MAP_GLOBAL)}, "
                f"got {self.grasp_map_global!r}"
            )
        if self.grasp_window < 1 or self.grasp_window % 2 == 0:
            raise ValueError(f"policy.grasp_window must be odd and >= 1, got {self.grasp_window}")
        if self.segments not in ("interaction", "plan"):
            raise ValueError(f"policy.segments must be interaction or plan, got {self.segments!r}")
        if self.execution not in EXECUTIONS:
            raise ValueError(
                f"policy.execution must be one of {list(EXECUTIONS)}, got {self.execution!r}"
            )
        if self.hold_return and self.discount > 0:
            raise ValueError(
                "policy.hold_return needs policy.discount=0 (it is the grasp's recorded outcome; "
                "a discount would count what follows twice)"
            )
        if self.alpha < 0:
            raise ValueError(f"policy.alpha must be >= 0, got {self.alpha}")
        if self.policy_freq < 1:
            raise ValueError("policy.policy_freq must be >= 1")
        if not 0 <= self.tau <= 1:
            raise ValueError("policy.tau must be in [0, 1]")


@register_policy("dense_td3bc")
@dataclass
class DenseTD3BCConfig(TD3BCConfig):
    """Dense-observation TD3-BC: single-step, with a fresh observation every 3 s of sim time
    at evaluation (an extra camera); the round still starts at the observe pose."""

    dense_period_s: float = 3.0
    """Sim seconds between observations at evaluation."""
    seconds_per_waypoint: float = 0.25
    """Nominal sim seconds per waypoint (the dataset's 4 fps), to turn the period into
    waypoints."""

    @property
    def dense_every_waypoints(self) -> int:
        return max(1, round(self.dense_period_s / self.seconds_per_waypoint))


@register_policy("frameskip_td3bc")
@dataclass
class FrameskipTD3BCConfig(TD3BCConfig):
    """Frameskip TD3-BC: one target per interaction, repeated over the whole interval."""

    @property
    def transition(self) -> str:
        return "interaction"


@dataclass
class SelectionConfig(TD3BCConfig):
    """Acting by critic-ranked candidates (the sequence policies, mars_td3bc and
    multistep_td3bc): the actor's action among K proposals of its head, then cross-entropy
    refinement; the same budget for both, so the comparison of the two action spaces is on
    equal selection."""

    candidates: int = 0
    """Acting only. 0 = execute the actor's action (the paper's). K > 0 = also draw K proposals
    of the action head and execute whichever of the K + 1 the critic values most (min of the
    twin Q), as BCQ selects among generative samples. mars_td3bc draws K latents from MARS's
    prior N(0, I) with the actor's v; multistep_td3bc shifts the actor's sequence by a random
    planar offset and a random yaw (heads.SequenceHead). grasp-mars-eval --policy.candidates=K
    overrides it for a trained folder."""

    refine_iters: int = 0
    """Acting only, with candidates K > 0. Cross-entropy refinement (QT-Opt's CEM, in the head's
    action space, MARS's latent space for mars_td3bc): after ranking the K + 1 candidates, draw
    K more from a Gaussian fitted to the best refine_elites of all seen so far, this many
    times, and execute the best of all.
    grasp-mars-eval --policy.refine_iters=N overrides it for a trained folder."""
    map_proposals: int = 0
    """Acting only, with the fcn grasp-map critic. M > 0 = also propose the M best grasps of the
    critic's value maps (over every yaw bin, on objects, at least 2 cm apart): for each, the
    scripted grasp sequence from the hand to it, in the head's action space (mars_td3bc through
    MARS's encoder, multistep_td3bc as it is), ranked with the other candidates (their decoded
    grasp, not the map's pose, is what the critic values). grasp-mars-eval
    --policy.map_proposals=M overrides it for a trained folder."""
    failure_memory: bool = False
    """Acting only, with candidates or map_proposals. Remember the round's failed grasps (a
    close, then the gripper open again with nothing lifted) and rank every candidate that grasps
    within 3 cm of one behind the others, as the oracle and the heightmap rule try other objects
    before one they failed on. grasp-mars-eval --policy.failure_memory=true overrides it."""
    refine_elites: int = 8
    """Candidates the refinement's Gaussian is fitted to."""
    rank_heads: int = 0
    """Acting only, with candidates K > 0. How many critic heads rank the candidates by their
    min, 0 for all (min of the twin Q, as the TD3 target) or 1 for Q1 alone (as TD3's actor loss
    uses; half the critic's work, measured 3-4 points worse). grasp-mars-eval
    --policy.rank_heads=N overrides it."""
    flip_average: bool = False
    """Acting only, with a crop grasp-map critic. Rank candidates by the mean of each crop's value
    over its four mirror images (the critic was trained on mirrored crops; test-time
    augmentation, 4x the crop CNN's work). grasp-mars-eval --policy.flip_average=true overrides
    it for a trained folder."""

    @property
    def selection(self) -> Selection:
        return Selection(
            self.candidates, self.refine_iters, self.map_proposals, self.failure_memory,
            self.refine_elites, self.rank_heads, self.flip_average,
        )  # fmt: skip

    def validate(self) -> None:
        super().validate()
        if self.candidates < 0:
            raise ValueError(f"policy.candidates must be >= 0, got {self.candidates}")
        if self.refine_iters < 0:
            raise ValueError(f"policy.refine_iters must be >= 0, got {self.refine_iters}")
        if self.map_proposals < 0:
            raise ValueError(f"policy.map_proposals must be >= 0, got {self.map_proposals}")
        if self.map_proposals and not (self.grasp_map and self.grasp_map_net == "fcn"):
            raise ValueError(
                "policy.map_proposals needs the fcn grasp-map critic "
                "(policy.grasp_map=true, policy.grasp_map_net=fcn)"
            )
        if self.refine_elites < 1:
            raise ValueError(f"policy.refine_elites must be >= 1, got {self.refine_elites}")
        heads = self.grasp_map_heads if self.grasp_map else 2
        if not 0 <= self.rank_heads <= heads:
            raise ValueError(f"policy.rank_heads must be in 0..{heads}, got {self.rank_heads}")
        if self.flip_average and not (self.grasp_map and self.grasp_map_net == "crop"):
            raise ValueError(
                "policy.flip_average needs a crop grasp-map critic "
                "(policy.grasp_map=true, policy.grasp_map_net=crop)"
            )


@register_policy("multistep_td3bc")
@dataclass
class MultistepTD3BCConfig(SelectionConfig):
    """Multistep TD3-BC: the actor outputs the 16-waypoint sequence directly (16 x 5 = 80-d with
    the yaw and the gripper, 48-d for the hand alone)."""

    critic_lr: float = 1e-3
    """Critic learning rate (App. B, Multistep-TD3)."""

    @property
    def action_head(self) -> type[ActionHead]:
        return SequenceHead

    @property
    def transition(self) -> str:
        return "interaction"


@register_policy("mars_td3bc")
@dataclass
class MarsTD3BCConfig(SelectionConfig):
    """MARS-TD3-BC: the actor picks (z, v) in a trained MARS latent space, the MARS decoder
    turns them into the sequence."""

    mars_path: str | None = None
    """Trained MARS folder (grasp-mars-train --policy.type=mars); copied into the policy."""

    @property
    def action_head(self) -> type[ActionHead]:
        return LatentHead

    @property
    def transition(self) -> str:
        return "interaction"
