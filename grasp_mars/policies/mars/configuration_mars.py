"""Configuration of MARS, the scale-conditioned, dynamics-aware multi-step action VAE."""

from __future__ import annotations

from dataclasses import dataclass

from grasp_mars.constants import ACTION_DIM, HORIZON
from grasp_mars.policies.base import GraspMarsPolicyConfig, register_policy

ENCODER_STATES = ("sequence", "endpoints", "start")


@register_policy("mars")
@dataclass
class MarsConfig(GraspMarsPolicyConfig):
    """MARS (paper section 4.1-4.2, App. B; HyAR's layer layout). Ablations: use_scale=false
    (no v condition), use_dynamics=false (no state-residual head); both false is a plain c-VAE."""

    horizon: int = HORIZON
    """Waypoints per action sequence (c)."""
    action_dim: int = ACTION_DIM
    """Dimensions of one waypoint, 5 (the dataset's whole action, the normalised Cartesian hand
    target, its yaw and the gripper command, > 0 closed) | 4 (the paper's fixed wrist, the hand
    target and the gripper command, executed at yaw 0) | 3 (the hand target alone, at yaw 0,
    the gripper following the 4-phase commands)."""
    state_dim: int = 512
    """Size of observation.environment_state (the depth encoder's output)."""
    robot_state: bool = False
    """Also condition on observation.state, the robot's own state (hand x, y, z, its yaw and the
    gripper's width; without the yaw unless action_dim is 5), appended to the embedding. Never
    dropped out (state_dropout applies to the embedding)."""
    segments: str = "interaction"
    """What one training sequence is. interaction (from one observation to the next, the
    paper's) | plan (each 16-waypoint plan of the recording policy from the frame where it
    starts, across the observations in between; for datasets recorded under random or shorter
    intervals by the phase-aware random policy, and the same as interaction under the fixed
    protocol)."""
    latent_dim: int = 8
    """Size of the latent action z."""
    hidden_dim: int = 256
    """Width of every hidden layer (the fused branches, trunk and heads)."""
    encoder_states: str = "start"
    """Which states condition the encoder q(z | u, s, v). sequence (the paper's s_{t..t+c}, the
    state before each waypoint and the next observation) | endpoints (s_t and s_{t+c}) | start
    (s_t only: 4x faster and the lowest held-out reconstruction error on our data, so the
    default everywhere)."""
    use_scale: bool = True
    """Condition encoder and decoder on the action transition scale v (Eq. 3)."""
    use_dynamics: bool = True
    """Train the cascaded head that predicts delta = s_{t+c} - s_t (Eq. 6-7)."""
    scale_bound: float = 2.0
    """B of Eq. 3, the largest change of one action dimension between waypoints (2 for
    actions in [-1, 1])."""
    kl_weight: float = 0.5
    """Weight of the KL term."""
    dynamics_weight: float = 5.0
    """beta, the weight of the dynamics loss L_dy (Eq. 8)."""
    standardize_actions: str = "per_dim"
    """How the VAE standardises sequences (dataset statistics kept with the model; see the
    model's docstring). global (minus the mean sequence, over one std shared by all waypoint
    coordinates) | per_dim (each waypoint coordinate by its own std) | none."""
    state_dropout: float = 0.5
    """Dropout on the normalised states that enter the encoder and the decoder, in training
    only. A regulariser: without it the state pathway memorises the training chunks (see the
    MARS issue's note)."""
    action_std_floor: float = 0.01
    """Smallest std used to standardise a waypoint coordinate (fixed waypoints have ~0)."""
    log_std_min: float = -4.0
    """Lower clamp of the encoder's log sigma."""
    log_std_max: float = 15.0
    """Upper clamp of the encoder's log sigma."""
    latent_percentiles: tuple[float, float] = (2.0, 98.0)
    """Percentiles of the encoded z (training chunks) that bound each latent dimension."""
    optimizer_lr: float = 1e-3
    """Adam learning rate of the VAE."""

    def __post_init__(self) -> None:
        super().__post_init__()
        self.validate()

    def validate(self) -> None:
        if self.encoder_states not in ENCODER_STATES:
            raise ValueError(
                f"policy.encoder_states must be one of {ENCODER_STATES}, "
                f"got {self.encoder_states!r}"
            )
        if self.segments not in ("interaction", "plan"):
            raise ValueError(f"policy.segments must be interaction or plan, got {self.segments!r}")
        if self.standardize_actions not in ("global", "per_dim", "none"):
            raise ValueError(
                "policy.standardize_actions must be global, per_dim or none, "
                f"got {self.standardize_actions!r}"
            )
        if not 0 <= self.state_dropout < 1:
            raise ValueError("policy.state_dropout must be in [0, 1)")
        for name in ("horizon", "action_dim", "state_dim", "latent_dim", "hidden_dim"):
            if getattr(self, name) < 1:
                raise ValueError(f"policy.{name} must be >= 1")
        if self.horizon < 2:
            raise ValueError("policy.horizon must be >= 2 (v needs two waypoints)")
        if self.scale_bound <= 0:
            raise ValueError("policy.scale_bound must be > 0")
        lo, hi = self.latent_percentiles
        if not 0 <= lo < hi <= 100:
            raise ValueError("policy.latent_percentiles must satisfy 0 <= low < high <= 100")

    @property
    def yaw(self) -> bool:
        """Its waypoints carry the hand's yaw (and its robot state reads it)."""
        return self.action_dim == ACTION_DIM

    @property
    def input_dim(self) -> int:
        """Width of the state MARS reads: the embedding, and the robot's state if used."""
        from grasp_mars.control.action_space import state_columns

        return self.state_dim + (len(state_columns(self.yaw)) if self.robot_state else 0)

    @property
    def variant(self) -> str:
        return {
            (True, True): "mars",
            (False, True): "no_v",
            (True, False): "no_dynamics",
            (False, False): "plain_vae",
        }[(self.use_scale, self.use_dynamics)]

    def n_encoder_states(self) -> int:
        return {"sequence": self.horizon + 1, "endpoints": 2, "start": 1}[self.encoder_states]
