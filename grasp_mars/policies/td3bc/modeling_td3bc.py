"""The TD3-BC family as lerobot policies: actor, twin critics, state normalisation, and what a
folder needs to act on its own (the depth encoder, and for MARS-TD3-BC the MARS decoder).

A saved folder::

    config.json, model.safetensors    the policy (actor, critics, state statistics)
    encoder/                          the depth encoder it was trained with (its own folder)
    mars/                             mars_td3bc only: the MARS model it acts through

``predict_action_chunk({"observation.environment_state": s})`` (or ``{"observation.depth": d}``,
which the policy encodes itself; with ``robot_state`` also ``{"observation.state": r}``, the
robot's own state) returns the ``(B, 16, 3)`` hand targets the executor runs with the 4-phase
gripper commands at yaw 0, or with ``gripper`` the ``(B, 16, 5)`` hand targets, yaws and gripper
commands (``(B, 16, 4)`` without the yaw, a fixed wrist): the single-step heads repeat their
target over the sequence (the arm moves there and holds still).
"""

from __future__ import annotations

import contextlib
import shutil
import warnings
from pathlib import Path

import numpy as np
import torch
from torch import Tensor

from grasp_mars.constants import (
    ACTION_DIM,
    GRIPPER_CLOSE_AFTER,
    GRIPPER_MAX_OPENING_M,
    HAND_DIM,
    YAW_INDEX,
)
from grasp_mars.control.action_space import YAW_HALF_RANGE_RAD, robot_state_of
from grasp_mars.data import features as F
from grasp_mars.perception.encoder import DepthEncoder
from grasp_mars.perception.heightmap import Heightmap
from grasp_mars.policies.base import GraspMarsPolicy
from grasp_mars.policies.mars import MarsPolicy
from grasp_mars.policies.td3bc.configuration_td3bc import (
    DenseTD3BCConfig,
    FrameskipTD3BCConfig,
    MarsTD3BCConfig,
    MultistepTD3BCConfig,
    TD3BCConfig,
)
from grasp_mars.policies.td3bc.core import TD3BC, Actor, Critic, min_q
from grasp_mars.policies.td3bc.grasp_features import GraspFeatureCritic
from grasp_mars.policies.td3bc.grasp_map import FAILURE_RADIUS_M, GraspMapCritic

ENCODER_DIR = "encoder"
MARS_DIR = "mars"


def _resolve(path: str | None, base: Path | None, what: str) -> Path:
    if not path:
        raise ValueError(f"{what} is required")
    p = Path(path)
    if not p.is_absolute() and base is not None and (Path(base) / p).exists():
        p = Path(base) / p
    if not p.is_dir():
        raise ValueError(f"{what} {p} is not a folder")
    return p


FAILURE_PENALTY = 2.0
"""Value a candidate loses per failed grasp near it (the values of a grasp lie in about [0, 1.5]:
one failure nearby puts it behind every grasp elsewhere)."""

GRASP_WAYPOINT = GRIPPER_CLOSE_AFTER  # the gripper schedule's grasp waypoint
"""The waypoint after which the gripper closes (the 4-phase sequences' pick point)."""


def feature_map_shape(enc_config) -> tuple[int, int, int]:
    """``(C, gh, gw)`` of a spatial encoder's state."""
    if enc_config.head != "spatial":
        raise ValueError("policy.grasp_features needs an encoder with head=spatial")
    gh, gw = enc_config.grid()
    return enc_config.state_dim // (gh * gw), gh, gw


OPEN_WIDTH_M = GRIPPER_MAX_OPENING_M - 0.004
"""A gripper at least this wide in the robot's state is open (narrower: closed, or closing)."""


def first_close(command: Tensor, closed_before: Tensor) -> tuple[Tensor, Tensor]:
    """Where a sequence of gripper commands ``(B, c)`` (> 0 closed) first closes, given the
    commanded state before it ``(B,)`` bool: the index ``(B,)`` (0 where none does) and whether
    one does ``(B,)`` bool. A sequence that starts closed over a closed gripper keeps holding:
    that is no close."""
    closed = command > 0
    prev = torch.cat([closed_before.reshape(-1, 1), closed[:, :-1]], 1)
    closes = closed & ~prev
    return closes.to(command.dtype).argmax(1), closes.any(1)


class GraspPoint:
    """``(normalised state, action) -> ((B, 4), gate)``: the grasp waypoint in world metres and
    the hand's yaw there in radians (0 for waypoints without one), differentiable in the action,
    and ``gate`` ``(B, 1)`` (1 where the sequence grasps there, 0 where it closes nowhere) or
    None.

    With the 4-phase gripper commands the grasp waypoint is waypoint 7 and every sequence
    grasps (gate None). A policy that outputs the gripper command grasps where its sequence
    first closes (:func:`first_close`; the gripper was closed before it when the robot's state
    says it is narrower than open), so a sequence that only carries or waits has gate 0. Shared
    (not copied) by a critic's target copy."""

    def __init__(self, policy: TD3BCPolicy):
        from grasp_mars.constants import ACTION_HIGH_WS_M, ACTION_LOW_WS_M
        from grasp_mars.constants import WORKSPACE_ORIGIN_WORLD_M as ORIGIN

        self.policy = policy
        self.low = _f32(np.asarray(ACTION_LOW_WS_M) + np.asarray(ORIGIN))
        self.span = _f32(np.asarray(ACTION_HIGH_WS_M) - np.asarray(ACTION_LOW_WS_M))

    def __deepcopy__(self, memo):
        return self

    def __call__(self, state_n: Tensor, action: Tensor) -> tuple[Tensor, Tensor | None]:
        """``state_n (B, .)`` and ``action (B, act_dim)``, or ``n`` actions per state ``(B * n,
        act_dim)`` (row-major), whose state is then decoded once (a latent head's)."""
        p = self.policy
        state = p.denormalize_state(state_n[:, : p.config.input_dim])  # the actor's part
        seq = p.actions_to_sequence(state, action)
        closed = p.gripper_closed(state).repeat_interleave(len(seq) // len(state), 0)
        return self.of_sequence(seq, closed)

    def of_sequence(self, seq: Tensor, closed: Tensor) -> tuple[Tensor, Tensor | None]:
        """The grasp pose ``(B, 4)`` and gate of sequences ``seq (B, c, d)`` in normalised
        units, the gripper closed before them where ``closed (B,)``."""
        gate = None
        if seq.shape[-1] == HAND_DIM:
            w = seq[:, GRASP_WAYPOINT]
        else:
            k, closes = first_close(seq[..., -1], closed)
            w = seq[torch.arange(len(seq)), k]
            gate = closes.to(seq.dtype)[:, None]
        g = w[:, :HAND_DIM].clamp(-1.0, 1.0)
        g = self.low.to(g) + (g + 1.0) * 0.5 * self.span.to(g)
        if w.shape[-1] == ACTION_DIM:
            yaw = w[:, YAW_INDEX : YAW_INDEX + 1].clamp(-1.0, 1.0) * YAW_HALF_RANGE_RAD
        else:
            yaw = g.new_zeros(len(g), 1)
        return torch.cat([g, yaw], 1), gate


def _f32(x) -> Tensor:
    return torch.as_tensor(np.asarray(x), dtype=torch.float32)


class GraspUV:
    """``(normalised state, action) -> (B, 2)`` the grasp waypoint's position in the depth
    image, in grid_sample coordinates ([-1, 1], x = column, y = row), differentiable in the
    action. Shared (not copied) by a critic's target copy."""

    def __init__(self, policy: TD3BCPolicy):
        from grasp_mars.geometry import camera_intrinsics, camera_pose

        self.point = GraspPoint(policy)
        cam = policy.encoder.camera  # the camera of its training images
        t = camera_pose(cam)
        self.k = _f32(camera_intrinsics(cam))
        self.r, self.t = _f32(t[:3, :3]), _f32(t[:3, 3])
        self.size = _f32([cam.width, cam.height])

    def __deepcopy__(self, memo):
        return self

    def __call__(self, state_n: Tensor, action: Tensor) -> Tensor:
        world = self.point(state_n, action)[0][:, :HAND_DIM]
        cam = (world - self.t.to(world)) @ self.r.to(world)  # R^T (p - t), row vectors
        z = cam[:, 2:3].clamp_min(1e-3)
        uv = cam[:, :2] / z * self.k[[0, 1], [0, 1]].to(world) + self.k[:2, 2].to(world)
        return uv / self.size.to(world) * 2.0 - 1.0


class GridCoords:
    """World xy -> the heightmap's grid_sample coordinates; shared by a target copy."""

    def __init__(self, heightmap: Heightmap):
        self.heightmap = heightmap

    def __deepcopy__(self, memo):
        return self

    def __call__(self, xy: Tensor) -> Tensor:
        return self.heightmap.grid_coords(xy)


class SliceActor(Actor):
    """sfujim's actor on the first ``state_dim`` entries of a longer critic state (the encoder's
    state; the heightmap behind it is for the grasp-map critic only)."""

    def __init__(self, state_dim: int, action_dim: int, hidden: list[int]):
        super().__init__(state_dim, action_dim, hidden)
        self.state_dim = state_dim

    def forward(self, state: Tensor) -> Tensor:
        return super().forward(state[:, : self.state_dim])


class TD3BCPolicy(GraspMarsPolicy):
    config_class = TD3BCConfig
    name = "td3bc"

    def __init__(
        self,
        config: TD3BCConfig,
        encoder_path: str | None = None,
        dataset_stats=None,
        dataset_meta=None,
        **kwargs,
    ):
        super().__init__(config)
        self.config = config
        base = Path(config.pretrained_path) if config.pretrained_path else None
        view = None
        if dataset_meta is not None:  # lerobot's make_policy, training on a dataset
            from grasp_mars.policies.lerobot_train import check_training_data

            view = check_training_data(config, dataset_meta)
            if not (encoder_path or config.encoder_path or base):
                encoder_path = view.get("encoder")
        self.encoder_source = _resolve(
            encoder_path or config.encoder_path or ENCODER_DIR, base, "the depth encoder folder"
        )
        # the encoder and MARS live in their own folders, not in this state dict
        self._aux: dict[str, torch.nn.Module | None] = {
            "encoder": DepthEncoder.from_pretrained(self.encoder_source).requires_grad_(False),
            "mars": None,
        }
        self.mars_source: Path | None = None
        if config.action_head.needs_mars:
            self.mars_source = _resolve(config.mars_path, base, "--policy.mars_path")
            self._aux["mars"] = MarsPolicy.from_pretrained(self.mars_source).requires_grad_(False)
            if self.mars.config.state_dim != config.state_dim:
                raise ValueError(
                    f"MARS at {self.mars_source} expects {self.mars.config.state_dim}-d states, "
                    f"the policy {config.state_dim}"
                )
            if self.mars.config.robot_state != config.robot_state:
                raise ValueError(
                    f"MARS at {self.mars_source} has robot_state={self.mars.config.robot_state}, "
                    f"the policy {config.robot_state}: set --policy.robot_state to match"
                )
            config.gripper = self.mars.config.action_dim > HAND_DIM  # its waypoints decide
            config.yaw = self.mars.config.yaw
        self.head = config.action_head(config.horizon, self.mars, config.waypoint_dim)
        self.act_dim = self.head.action_dim
        d = config.input_dim
        self.register_buffer("state_mean", torch.zeros(d))
        self.register_buffer("state_std", torch.ones(d))
        self.heightmap: Heightmap | None = None
        if config.grasp_map:
            self.heightmap = Heightmap(self.encoder.camera, config.grasp_map_cells)
            self.actor = SliceActor(d, self.act_dim, config.hidden_dims)
        else:
            self.actor = Actor(d, self.act_dim, config.hidden_dims)
        self.critic = self.build_critic()
        if view is not None and not base:  # lerobot-train: the view's statistics
            from grasp_mars.policies.lerobot_train import view_statistics

            stats = view_statistics(dataset_meta, config.robot_state, config.reads_yaw)
            self.set_state_normalization(stats["state_mean"], stats["state_std"])
        self._td3: TD3BC | None = None  # lerobot-train's critic optimiser and targets
        self._actor_stepped = False

    def build_critic(self) -> torch.nn.Module:
        """The critic the config names (fresh weights): the grasp-map critic, the grasp-feature
        critic or sfujim's twin MLPs."""
        config, d = self.config, self.config.input_dim
        if config.grasp_map:
            critic = GraspMapCritic(
                d,
                self.act_dim,
                config.hidden_dims,
                config.grasp_map_cells,
                config.grasp_map_crop,
                GraspPoint(self),
                GridCoords(self.heightmap),
                config.grasp_map_global,
                config.grasp_map_heads,
                config.grasp_map_net,
                config.grasp_map_yaw_bins,
                trunk_channels=config.grasp_map_channels,
            )
            critic.flip_average = config.selection.flip_average
            return critic
        if config.grasp_features:
            return GraspFeatureCritic(
                config.state_dim,
                self.act_dim,
                config.hidden_dims,
                feature_map_shape(self.encoder.config),
                config.grasp_window,
                GraspUV(self),
            )
        return Critic(d, self.act_dim, config.hidden_dims)

    @property
    def encoder(self) -> DepthEncoder:
        return self._aux["encoder"]

    @property
    def mars(self) -> MarsPolicy | None:
        return self._aux["mars"]

    def _apply(self, fn, *args, **kwargs):  # .to(device) moves the encoder and MARS too
        self.__dict__.pop("_traces", None)
        super()._apply(fn, *args, **kwargs)
        for m in self._aux.values():
            if m is not None:
                m._apply(fn, *args, **kwargs)
        return self

    def set_state_normalization(self, mean, std) -> None:
        self.state_mean.copy_(torch.as_tensor(mean, dtype=torch.float32))
        self.state_std.copy_(torch.as_tensor(std, dtype=torch.float32) + self.config.state_eps)

    def gripper_closed(self, state: Tensor) -> Tensor:
        """``(B,)`` bool: whether raw states say the gripper is closed (narrower than open); all
        False for a policy that does not read the robot's state."""
        if not self.config.robot_state:
            return torch.zeros(len(state), dtype=torch.bool, device=state.device)
        return state[:, self.config.input_dim - 1] < OPEN_WIDTH_M

    def normalize_state(self, s: Tensor) -> Tensor:
        """The actor's state (the embedding, and the robot's state if read) normalised; a
        heightmap behind it (grasp_map) passes as it is."""
        d = self.config.input_dim
        if s.shape[-1] == d:
            return (s - self.state_mean) / self.state_std
        return torch.cat([(s[..., :d] - self.state_mean) / self.state_std, s[..., d:]], -1)

    def denormalize_state(self, s_n: Tensor) -> Tensor:
        d = self.config.input_dim
        if s_n.shape[-1] == d:
            return s_n * self.state_std + self.state_mean
        return torch.cat([s_n[..., :d] * self.state_std + self.state_mean, s_n[..., d:]], -1)

    def heightmap_states(self, state: Tensor, depth: Tensor | np.ndarray) -> Tensor:
        """``[state, heightmap(depth) flattened]``: the grasp-map critic's input (the encoder's
        ``state`` unchanged for other policies)."""
        if self.heightmap is None:
            return state
        hm = self.heightmap(depth).reshape(len(state), -1).to(state)
        return torch.cat([state, hm], 1)

    # ---- acting ----------------------------------------------------------------------
    def _state(self, batch: dict[str, Tensor]) -> Tensor:
        if self.heightmap is not None and F.DEPTH not in batch:
            raise ValueError(f"a grasp_map policy needs {F.DEPTH!r} (its heightmap)")
        if F.ENV_STATE in batch:
            s = batch[F.ENV_STATE]
        elif F.DEPTH in batch:
            s = self.encoder(batch[F.DEPTH])
        else:
            raise ValueError(f"batch needs {F.ENV_STATE!r} or {F.DEPTH!r}")
        if self.config.robot_state:
            if F.STATE not in batch:
                raise ValueError(f"this policy reads the robot's state, the batch needs {F.STATE}")
            s = torch.cat([s, robot_state_of(batch[F.STATE], self.config.reads_yaw).to(s)], -1)
        return self.heightmap_states(s, batch[F.DEPTH]) if self.heightmap is not None else s

    def actions_to_sequence(self, state: Tensor, action: Tensor) -> Tensor:
        """Actor outputs ``(B, act_dim)`` in [-1, 1] -> the ``(B, 16, 3)`` (with the gripper
        ``(B, 16, 5)``, or ``(B, 16, 4)`` for a fixed wrist) sequence (the head's mapping,
        which reads the actor's part of the state)."""
        return self.head.to_sequence(state[:, : self.config.input_dim], action)

    @torch.no_grad()
    def actor_action(self, batch: dict[str, Tensor]) -> Tensor:
        """The actor's raw output ``(B, act_dim)`` in [-1, 1] (target, sequence or z and v)."""
        return self.actor(self.normalize_state(self._state(batch)))

    @torch.no_grad()
    def select_action(self, batch: dict[str, Tensor], **kwargs) -> Tensor:
        """lerobot's acting call, in the ``grasp_cell`` environment (``lerobot-eval``): the
        ``(B, 80)`` flattened ``(16, 5)`` sequence each environment of the batch runs next,
        decided as ``grasp-mars-eval`` decides it (:class:`~grasp_mars.policies.learned.EnvActing`:
        the environment's context says when a round starts, what ran and what failed)."""
        acting = self.__dict__.get("_env_acting")
        if acting is None:
            from grasp_mars.policies.learned import EnvActing

            acting = self.__dict__["_env_acting"] = EnvActing(self)
        return acting.act(batch)

    def reset(self) -> None:
        """lerobot's reset before a batch of episodes: forget every round's acting state."""
        acting = self.__dict__.get("_env_acting")
        if acting is not None:
            acting.reset()

    def set_acting(self, **settings) -> None:
        """Override acting settings of a trained policy (``candidates``, ``refine_iters``,
        ``flip_average``, ``grasp_map_yaw_bins`` of a sequence policy), validated by its config
        like every other field."""
        for flag, value in settings.items():
            if not hasattr(self.config, flag):
                raise ValueError(
                    f"policy.{flag} applies to mars_td3bc and multistep_td3bc policies, "
                    f"this is {self.config.type}"
                )
            setattr(self.config, flag, value)
        self.config.validate()
        self.__dict__.pop("_traces", None)
        if isinstance(self.critic, GraspMapCritic):
            self.critic.flip_average = bool(self.config.flip_average)
            self.critic.yaw_bins = int(self.config.grasp_map_yaw_bins)

    def reseed_candidates(self, seed: int) -> None:
        """Seed the draws of ``candidates`` (the round runner does it per round)."""
        self._candidate_gen = torch.Generator().manual_seed(int(seed))

    def executed_grasps(self, chunks, states: np.ndarray) -> tuple[Tensor, Tensor | None]:
        """The grasp pose ``(N, 4)`` (world x, y, z, yaw) and gate ``(N, 1)`` (None with the
        4-phase commands) of each recorded chunk's executed sequence, where its gripper first
        closes (the robot's state before it says whether the gripper was closed): what the
        grasp-map critic is trained at for the data's own actions (``grasp_map_executed``)."""
        seq = torch.as_tensor(chunks.waypoints(self.head.dim), dtype=torch.float32)
        closed = self.gripper_closed(torch.as_tensor(states[chunks.start], dtype=torch.float32))
        point = GraspPoint(self)
        return point.of_sequence(seq, closed)

    def value_maps(self, state_n: Tensor):
        """The critic's grasp-value maps of normalised states (computed once per decision and
        read by every candidate), or None for a critic without them."""
        maps = getattr(self.critic, "value_maps", None)
        return maps(state_n) if maps is not None else None

    def map_proposals(self, state_n: Tensor, action: Tensor, k: int, maps) -> Tensor:
        """``(B, k, act_dim)`` proposals at the value maps' ``k`` best grasps
        (:meth:`GraspMapCritic.top_poses`): for each, the scripted 4-phase grasp sequence from
        the hand (the robot's state; without it the approach starts above the grasp) to that
        pose (:func:`~grasp_mars.policies.scripted.grasp_plan`), in the head's action space
        (MARS's encoder for mars_td3bc, :meth:`ActionHead.from_sequences`). A row whose maps
        found fewer than ``k``, or whose gripper is closed (what it holds goes to the box, not
        into a new grasp), gets the actor's ``action`` in their place. A fixed wrist's proposals
        come from the yaw-0 map alone; with ``failure_memory`` none lies near a failed grasp
        while others remain."""
        from grasp_mars.control.action_space import waypoint_columns
        from grasp_mars.policies.scripted import PRE_GRASP_CLEARANCE_M, grasp_plan

        heads = self.config.selection.rank_heads or None
        turns = self.head.dim == ACTION_DIM  # a fixed wrist grasps at yaw 0
        avoid = self.failed_xy()
        poses, real = self.critic.top_poses(maps, k, heads=heads, avoid=avoid, turns=turns)
        state = self.denormalize_state(state_n)[:, : self.config.input_dim]
        p = poses.double().cpu().numpy()
        if self.config.robot_state:  # the hand's x, y, z lead the robot's state
            d = self.config.state_dim
            start = state[:, d : d + HAND_DIM].double().cpu().numpy()
        else:
            start = p[..., 0, :HAND_DIM] + np.r_[0.0, 0.0, PRE_GRASP_CLEARANCE_M]
        cols = waypoint_columns(self.head.dim)
        seq = grasp_plan(start[:, None], p[..., :HAND_DIM], p[..., 3])[..., cols]
        seq = torch.as_tensor(np.clip(seq, -1.0, 1.0)).to(action)
        prop = self.head.from_sequences(state, seq)
        keep = real & ~self.gripper_closed(state)[:, None]
        return torch.where(keep[..., None], prop, action[:, None].expand_as(prop))

    def candidates(
        self, state_n: Tensor, action: Tensor, k: int, maps=None
    ) -> tuple[Tensor, Tensor]:
        """The actor's ``action``, ``map_proposals`` grasps of the value maps
        (:meth:`map_proposals`) and ``k`` prior draws per row (normalised states ``state_n``):
        ``(B, 1 + m + k, act_dim)`` candidates (the actor's first) and their min(Q1, Q2)
        ``(B, 1 + m + k)``; ``maps``: :meth:`value_maps` of ``state_n``."""
        gen = getattr(self, "_candidate_gen", None)
        if gen is None:
            self.reseed_candidates(0)
            gen = self._candidate_gen
        parts = [action[:, None]]
        m = self.config.selection.map_proposals
        if m > 0 and maps is not None:
            parts.append(self.map_proposals(state_n, action, m, maps))
        if k > 0:
            parts.append(self.head.prior_candidates(action, k, gen))
        cand = torch.cat(parts, 1)
        return cand, self.score(state_n, cand, maps)

    def score(self, state_n: Tensor, actions: Tensor, maps=None) -> Tensor:
        """The value that ranks ``n`` actions per state (``actions (B, n, act_dim)``), ``(B, n)``:
        min(Q1, Q2), the min over all heads of a grasp-map critic with more than two, or with
        ``rank_heads=1`` Q1 alone (half the critic's work). ``maps``: the critic's
        :meth:`value_maps` of ``state_n`` (None: computed per candidate); with them, acting
        (eval mode, no autograd) runs a TorchScript trace of this scoring per shape, the same
        values without Python's per-operation cost (:meth:`_traced_score`)."""
        b, n, d = actions.shape
        heads = self.config.selection.rank_heads or None
        if maps is not None and self.trace_scoring and not self.training:
            if not torch.is_grad_enabled():
                q = self._traced_score(state_n, actions, maps, heads)
                pen = self.failure_penalty(state_n, actions)
                return q if pen is None else q - pen
        if hasattr(self.critic, "score"):  # the grasp-map critic: no repeated heightmaps
            qs = self.critic.score(state_n, actions, heads, maps)
        else:
            qs = self.critic(state_n.repeat_interleave(n, 0), actions.reshape(-1, d))
            qs = qs[:heads] if heads else qs
        q = min_q(qs).reshape(b, n)
        pen = self.failure_penalty(state_n, actions) if not self.training else None
        return q if pen is None else q - pen

    trace_scoring = True
    """Whether acting with value maps runs the traced scoring (False: eager, the reference)."""

    def remember_failed(self, poses) -> None:
        """The grasps of this round that failed, ``(n, 3)`` world x, y (m) and yaw (rad), or
        None to forget them: with ``failure_memory``, every candidate whose grasp lies within
        FAILURE_RADIUS_M of one loses FAILURE_PENALTY of value per such failure, so the policy
        tries elsewhere first (as the oracle's memory tries other objects first)."""
        self._failed = None if poses is None or len(poses) == 0 else _f32(poses).reshape(-1, 3)

    def failure_penalty(self, state_n: Tensor, actions: Tensor) -> Tensor | None:
        """``(B, n)`` value to subtract from ``n`` actions per state for the remembered failed
        grasps near theirs (:meth:`remember_failed`), or None when there is nothing to
        subtract."""
        failed = getattr(self, "_failed", None)
        if failed is None or not self.config.selection.failure_memory:
            return None
        b, n, d = actions.shape
        g, gate = GraspPoint(self)(state_n, actions.reshape(b * n, d))
        near = torch.cdist(g[:, :2], failed[:, :2].to(g)) < FAILURE_RADIUS_M
        pen = FAILURE_PENALTY * near.sum(1, keepdim=True).to(g)
        return (pen if gate is None else pen * gate).reshape(b, n)

    def failed_xy(self) -> Tensor | None:
        """The remembered failed grasps' world xy ``(n, 2)`` under ``failure_memory``, or
        None."""
        failed = getattr(self, "_failed", None)
        if failed is None or not self.config.selection.failure_memory:
            return None
        return failed[:, :2]

    def _traced_score(self, state_n: Tensor, actions: Tensor, maps, heads: int | None) -> Tensor:
        """:meth:`score` with ``maps`` through ``torch.jit.trace``, one trace per (shapes, heads,
        dtype, device), made at its first call (a few hundred ms) and dropped when the policy
        changes mode, device or weights. The trace fixes what depends on shapes only (the
        candidates' count, which heads); the values are the eager path's
        (``tests/test_grasp_map.py``)."""
        key = (
            *(tuple(t.shape) for t in (state_n, actions, maps.features)),
            heads,
            state_n.dtype,
            state_n.device,
        )  # (the maps' shape: their yaw bins)
        traces = self.__dict__.setdefault("_traces", {})
        fn = traces.get(key)
        if fn is None:
            from grasp_mars.policies.td3bc.grasp_map import ValueMaps

            def scores(s, a, features, hmap, yaws, reach):
                m = ValueMaps(features, hmap, yaws, reach=reach)
                return min_q(self.critic.score(s, a, heads, m))

            params = [q for m in (self, *filter(None, self._aux.values())) for q in m.parameters()]
            grads = [q.requires_grad for q in params]
            for q in params:  # a trace holds the weights as constants, which may not need grad
                q.requires_grad_(False)
            try:
                with warnings.catch_warnings():  # they name shapes and constants, fixed per key
                    warnings.filterwarnings("ignore", category=torch.jit.TracerWarning)
                    fn = torch.jit.trace(
                        scores, (state_n, actions, maps.features, maps.hmap, maps.yaws, maps.reach),
                        check_trace=False,
                    )  # fmt: skip
            finally:
                for q, g in zip(params, grads, strict=True):
                    q.requires_grad_(g)
            traces[key] = fn
        return fn(state_n, actions, maps.features, maps.hmap, maps.yaws, maps.reach)

    def train(self, mode: bool = True):  # a new mode (or weights after training): new traces
        self.__dict__.pop("_traces", None)
        return super().train(mode)

    def load_state_dict(self, *args, **kwargs):
        self.__dict__.pop("_traces", None)
        return super().load_state_dict(*args, **kwargs)

    def refine(
        self,
        state_n: Tensor,
        cand: Tensor,
        q: Tensor,
        k: int,
        iters: int,
        elites: int,
        maps=None,
    ):
        """The cross-entropy method from ranked candidates ``cand (B, n, d)``, ``q (B, n)``:
        ``iters`` times, ``k`` draws around the best ``elites`` seen so far are ranked and
        added. Returns all candidates and their min(Q1, Q2)."""
        b = len(cand)
        for _ in range(iters):
            top = q.topk(min(elites, q.shape[1]), dim=1).indices
            elite = cand[torch.arange(b)[:, None], top]
            new = self.head.around(elite, k, self._candidate_gen)
            cand = torch.cat([cand, new], 1)
            q = torch.cat([q, self.score(state_n, new, maps)], 1)
        return cand, q

    def best_candidate(self, state_n: Tensor, action: Tensor, k: int) -> Tensor:
        """Of the actor's ``action`` and ``k`` prior latents per row (then ``refine_iters``
        rounds of refinement), the one with the highest min(Q1, Q2); ``(B, act_dim)``. A
        critic with value maps computes them once, for every candidate."""
        maps = self.value_maps(state_n)
        cand, q = self.candidates(state_n, action, k, maps)
        sel = self.config.selection
        if sel.refine_iters > 0:
            iters, elites = sel.refine_iters, sel.refine_elites
            draws = k or sel.map_proposals
            cand, q = self.refine(state_n, cand, q, draws, iters, elites, maps)
        return cand[torch.arange(len(cand)), q.argmax(1)]

    @torch.inference_mode()  # as no_grad, the same values, without autograd's bookkeeping
    def predict_action_chunk(self, batch: dict[str, Tensor], **kwargs) -> Tensor:
        state = self._state(batch)
        state_n = self.normalize_state(state)
        action = self.actor(state_n)
        k = self.config.selection.candidates
        if self.config.selection.draws:
            action = self.best_candidate(state_n, action, k)
        return self.actions_to_sequence(state, action).clamp(-1, 1)

    # ---- lerobot-train: forward is one TD3 update ----------------------------------------
    def get_optim_params(self):
        """lerobot-train's optimiser steps the actor; the critic's is the policy's own."""
        return self.actor.parameters()

    def td3(self) -> TD3BC:
        """The critic's optimiser and both target networks under lerobot-train (made at the
        first step, from the weights then; not part of the folder: a resumed run starts them
        afresh)."""
        if self._td3 is None:
            c = self.config
            self._td3 = TD3BC(
                self.actor, self.critic, actor_lr=None, critic_lr=c.critic_lr,
                discount=c.discount, tau=c.tau, policy_noise=c.policy_noise,
                noise_clip=c.noise_clip, policy_freq=c.policy_freq, alpha=c.alpha,
            )  # fmt: skip
        return self._td3

    def transition_batch(self, batch: dict[str, Tensor]) -> tuple:
        """A lerobot-train batch (:mod:`grasp_mars.policies.lerobot_train`) as TD3BC.train's
        arguments (normalised states, the head's BC targets, reward, not-done, BC mask) and the
        executed grasps the grasp-map critic is fitted at (None where it is not)."""
        from grasp_mars.control.action_space import waypoint_columns
        from grasp_mars.policies import lerobot_train as lt

        c = self.config
        s, s2 = lt.pair_states(batch, c.robot_state, c.reads_yaw)
        action = batch[F.ACTION].to(s)
        grasps = None
        if c.transition == "frame":
            if action.dim() != 2:
                raise ValueError(f"{c.type} trains on waypoints: action should be (B, 5)")
            target, bc_mask = action[:, waypoint_columns(c.waypoint_dim)], None
        else:
            mask = lt.executed_mask(batch)
            with torch.no_grad():
                target, bc_mask = self.head.batch_targets(action, mask, s[:, None])
                if c.grasp_map and c.grasp_map_executed:
                    seq = action[..., waypoint_columns(self.head.dim)]
                    grasps = GraspPoint(self).of_sequence(seq, self.gripper_closed(s))
        if self.heightmap is not None:
            cam = self.encoder.camera
            depth, depth2 = lt.depth_pair(batch, cam.height, cam.width)
            with torch.no_grad():
                s = self.heightmap_states(s, depth)
                s2 = self.heightmap_states(s2, depth2)
        reward = batch[F.REWARD].reshape(len(s), -1)[:, :1].to(s)
        not_done = 1.0 - lt.done_of(batch).to(s).reshape(-1, 1)
        with torch.no_grad():
            s_n, s2_n = self.normalize_state(s), self.normalize_state(s2)
        return (s_n, target, s2_n, reward, not_done, bc_mask), grasps

    def forward(self, batch: dict[str, Tensor]) -> tuple[Tensor, dict]:
        """One TD3-BC update as lerobot-train runs it: the critic's step here (its own
        optimiser), then, every policy_freq-th call, the actor's loss is returned for
        lerobot's optimiser to step and :meth:`update` moves both targets; between those the
        loss has no gradient for lerobot's optimiser to apply. The loss's value is always the
        critic's (what lerobot logs, as grasp-mars-train's log's loss)."""
        (s, a, s2, r, nd, m), grasps = self.transition_batch(batch)
        algo = self.td3()
        context = (
            self.critic.executed(a, *grasps) if grasps is not None else contextlib.nullcontext()
        )
        with context:
            info = algo.critic_update(s, a, s2, r, nd, stats=True)
            self._actor_stepped = algo.actor_due()
            critic_loss = torch.tensor(info["critic_loss"], device=s.device)
            if not self._actor_stepped:
                return critic_loss.requires_grad_(True), {**info, "loss": info["critic_loss"]}
            actor_loss, bc, lmbda = algo.actor_loss(s, a, m)
        info |= {"actor_loss": actor_loss.item(), "bc_loss": bc.item(), "lambda": lmbda.item()}
        # the actor's gradient with the critic's loss as the value lerobot logs
        loss = actor_loss + (critic_loss - actor_loss).detach()
        return loss, {**info, "loss": info["critic_loss"]}

    def update(self) -> None:
        """lerobot-train's call after its optimiser stepped: the targets follow an actor step."""
        if self._actor_stepped:
            self.td3().update_targets()
            self._actor_stepped = False

    # ---- saving: the folder carries its encoder (and MARS) -----------------------------
    def _save_pretrained(self, save_directory: Path) -> None:
        save_directory = Path(save_directory)
        for src, name in ((self.encoder_source, ENCODER_DIR), (self.mars_source, MARS_DIR)):
            if src is None:
                continue
            dst = save_directory / name
            if Path(src).resolve() != dst.resolve():
                if dst.exists():
                    shutil.rmtree(dst)
                # the model files only: a training folder's checkpoints stay behind
                shutil.copytree(src, dst, ignore=shutil.ignore_patterns("checkpoints"))
        if self.mars_source is not None:
            self.config.mars_path = MARS_DIR
        self.config.encoder_path = None  # the folder's own encoder/
        super()._save_pretrained(save_directory)


# One class per policy type, as lerobot finds them (``XConfig`` -> ``XPolicy`` in this module):
# the model is the same family, its config says what it decides and how it acts.
class DenseTD3BCPolicy(TD3BCPolicy):
    config_class = DenseTD3BCConfig
    name = "dense_td3bc"


class FrameskipTD3BCPolicy(TD3BCPolicy):
    config_class = FrameskipTD3BCConfig
    name = "frameskip_td3bc"


class MultistepTD3BCPolicy(TD3BCPolicy):
    config_class = MultistepTD3BCConfig
    name = "multistep_td3bc"


class MarsTD3BCPolicy(TD3BCPolicy):
    config_class = MarsTD3BCConfig
    name = "mars_td3bc"


POLICY_CLASSES = {
    cls.name: cls
    for cls in (
        TD3BCPolicy,
        DenseTD3BCPolicy,
        FrameskipTD3BCPolicy,
        MultistepTD3BCPolicy,
        MarsTD3BCPolicy,
    )
}
"""Each TD3-BC family type's class."""
