"""Action heads of the TD3-BC family: what the actor outputs, and how that becomes the 16-step
sequence the executor runs. This is the one place where the five policies differ in their
actions (the MARS paper's section 5.2 compares exactly these representations):

* :class:`SingleHead` (td3bc, dense_td3bc, frameskip_td3bc): one 3-d hand target (4-d with the
  gripper command), held for the rest of the interval (the arm moves there and stops);
* :class:`SequenceHead` (multistep_td3bc): the 16 x 3 sequence itself, 48-d (16 x 4, 64-d, with
  the gripper command);
* :class:`LatentHead` (mars_td3bc): (z, v) in a trained MARS latent space, decoded by MARS.

Every action lies in [-1, 1]^action_dim (the actor's tanh). A head is built per policy with the
horizon, the waypoint's dimensions (3: the hand target; 4: and the gripper command) and, for the
latent head, the MARS model it acts through, whose own ``action_dim`` decides; the config only
names its head class (``TD3BCConfig.action_head``).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import ClassVar

import numpy as np
import torch
from torch import Tensor

from grasp_mars.constants import ACTION_DIM, HAND_DIM, HORIZON, YAW_INDEX
from grasp_mars.data.chunks import Chunks


class ActionHead(ABC):
    """The actor's action space. ``to_sequence`` maps ``(B, action_dim)`` actions to the
    ``(B, horizon, dim)`` sequence; ``targets`` gives the behaviour-cloning target of each
    recorded interaction (its executed sequence in this head's units)."""

    name: ClassVar[str] = ""
    needs_mars: ClassVar[bool] = False
    """Whether the head acts through a trained MARS model (the policy folder then carries it)."""
    whole_sequence: ClassVar[bool] = True
    """Whether one action describes a whole sequence with its own grasp point (what the
    grasp-feature critic and the held-out diagnostics need)."""

    def __init__(self, horizon: int = HORIZON, mars=None, dim: int = HAND_DIM):
        if self.needs_mars and mars is None:
            raise ValueError(f"the {self.name} head needs a MARS model")
        self.horizon = horizon
        self.mars = mars
        self.dim = int(mars.config.action_dim) if mars is not None else int(dim)
        """Dimensions of one waypoint (3: hand; 4: hand and gripper command)."""

    @property
    @abstractmethod
    def action_dim(self) -> int: ...

    @abstractmethod
    def to_sequence(self, state: Tensor, action: Tensor) -> Tensor:
        """``(B, action_dim)`` actions in raw states ``(B, input_dim)`` -> ``(B, c, dim)``."""

    @abstractmethod
    def targets(
        self, chunks: Chunks, states: np.ndarray, idx: np.ndarray | None = None, clip: bool = True
    ) -> tuple[np.ndarray, np.ndarray | None]:
        """``(N, action_dim)`` BC targets of chunks ``idx`` (all by default) and an optional
        ``(N, action_dim)`` mask of the dimensions the BC term should see."""

    @abstractmethod
    def batch_targets(
        self, action: Tensor, mask: Tensor, cond_states: Tensor
    ) -> tuple[Tensor, Tensor | None]:
        """:meth:`targets` of a batch of chunks (a ``lerobot-train`` batch of the chunk view):
        ``action (B, c, 5)`` the recorded waypoints (zeros where padded), ``mask (B, c)`` the
        executed ones, ``cond_states (B, n, input_dim)`` the raw states MARS's encoder reads."""

    def prior_candidates(self, action: Tensor, k: int, generator: torch.Generator) -> Tensor:
        """``(B, k, action_dim)`` alternatives to ``action`` drawn from the head's prior, for
        critic-ranked selection; only heads with a generative prior have them."""
        raise ValueError(f"policy.candidates needs a latent (MARS) head, not {self.name}")

    def around(self, elites: Tensor, k: int, generator: torch.Generator) -> Tensor:
        """``(B, k, action_dim)`` draws from a Gaussian fitted to ``elites (B, e, action_dim)``
        (the cross-entropy method's step); only heads with a generative prior have it."""
        raise ValueError(f"policy.refine_iters needs a latent (MARS) head, not {self.name}")

    def from_sequences(self, state: Tensor, seq: Tensor) -> Tensor:
        """The actions ``(B, k, action_dim)`` that stand for ``k`` sequences per state ``seq
        (B, k, c, dim)`` (normalised waypoints) in raw states ``(B, input_dim)``: how proposals
        made as sequences (the value maps' grasps, :meth:`TD3BCPolicy.map_proposals`) enter this
        head's action space; only whole-sequence heads have it."""
        raise ValueError(f"policy.map_proposals needs a sequence or latent head, not {self.name}")


class SingleHead(ActionHead):
    """One hand target; the sequence repeats it. Its BC target for an interaction is the first
    executed waypoint (frame transitions use each frame's own action instead)."""

    name = "single"
    whole_sequence = False

    @property
    def action_dim(self) -> int:
        return self.dim

    def to_sequence(self, state: Tensor, action: Tensor) -> Tensor:
        return action.unsqueeze(1).expand(-1, self.horizon, -1).clone()

    def targets(self, chunks, states, idx=None, clip=True):
        return _chunk_targets(self, chunks, idx)

    def batch_targets(self, action, mask, cond_states):
        u = _columns(action, self.dim)
        first = mask.to(torch.int8).argmax(1)
        return u[torch.arange(len(u), device=u.device), first], None


PROPOSAL_XY_STD = 0.3
"""Std of a sequence proposal's planar shift in normalised units (0.3 = 4.5 cm over the 30 cm
workspace)."""
PROPOSAL_Z_STD = 0.05
"""Std of its height shift (0.05 = 0.75 cm)."""


def _wrap_yaw(a: Tensor) -> Tensor:
    """Normalised yaws into ``[-1, 1)`` (one half turn: the same parallel-jaw grasp)."""
    return torch.remainder(a + 1.0, 2.0) - 1.0


class SequenceHead(ActionHead):
    """The sequence itself. A cut sequence is padded by repeating its last executed waypoint,
    and the padding is masked out of the BC term.

    Its candidates for critic-ranked selection (multistep_td3bc's equal selection) are in the
    raw sequence space: the actor's sequence moved as a whole, a planar shift
    N(0, PROPOSAL_XY_STD), a height shift N(0, PROPOSAL_Z_STD) and, with the yaw, a uniform
    turn, so every proposal keeps the actor's shape (approach, grasp, carry) and its gripper
    commands; refinement is the cross-entropy method per dimension over the sequence."""

    name = "sequence"

    def prior_candidates(self, action: Tensor, k: int, generator: torch.Generator) -> Tensor:
        """``k`` copies of the actor's sequence, each shifted and turned as a whole."""
        b, d = action.shape
        seq = action.reshape(b, 1, self.horizon, self.dim).expand(b, k, -1, -1).clone()
        shift = torch.randn(b, k, 1, 3, generator=generator).to(action)
        shift = shift * action.new_tensor([PROPOSAL_XY_STD, PROPOSAL_XY_STD, PROPOSAL_Z_STD])
        seq[..., :HAND_DIM] = seq[..., :HAND_DIM] + shift
        if self.dim == ACTION_DIM:  # a uniform turn of the whole sequence
            turn = torch.rand(b, k, 1, generator=generator).to(action) * 2 - 1
            seq[..., YAW_INDEX] = _wrap_yaw(seq[..., YAW_INDEX] + turn)
        return seq.clamp(-1.0, 1.0).reshape(b, k, d)

    def around(self, elites: Tensor, k: int, generator: torch.Generator) -> Tensor:
        """N(mean, std) of the elites per dimension (std at least 0.02), clipped; the yaw's
        spread about the best elite's yaw, wrapped."""
        b, e, d = elites.shape
        x = elites.reshape(b, e, self.horizon, self.dim).clone()
        if self.dim == ACTION_DIM:  # yaws as offsets from the best elite's, across the wrap
            ref = x[:, :1, :, YAW_INDEX]
            x[..., YAW_INDEX] = ref + _wrap_yaw(x[..., YAW_INDEX] - ref)
        x = x.reshape(b, e, d)
        mean, std = x.mean(1, keepdim=True), x.std(1, keepdim=True, unbiased=False)
        eps = torch.randn(b, k, d, generator=generator).to(elites)
        new = (mean + eps * std.clamp_min(0.02)).reshape(b, k, self.horizon, self.dim)
        if self.dim == ACTION_DIM:
            new[..., YAW_INDEX] = _wrap_yaw(new[..., YAW_INDEX])
        return new.clamp(-1.0, 1.0).reshape(b, k, d)

    @property
    def action_dim(self) -> int:
        return self.horizon * self.dim

    def to_sequence(self, state: Tensor, action: Tensor) -> Tensor:
        return action.reshape(-1, self.horizon, self.dim)

    def from_sequences(self, state: Tensor, seq: Tensor) -> Tensor:
        """The sequences themselves, flattened."""
        return seq.reshape(seq.shape[0], seq.shape[1], -1)

    def targets(self, chunks, states, idx=None, clip=True):
        return _chunk_targets(self, chunks, idx)

    def batch_targets(self, action, mask, cond_states):
        """The sequence with each padded waypoint repeating the last executed one before it
        (zeros before the first), and the mask per action dimension."""
        u = _columns(action, self.dim)
        k = torch.arange(u.shape[1], device=u.device).expand(len(u), -1)
        last = torch.where(mask, k, torch.zeros_like(k)).cummax(1).values
        filled = u.gather(1, last.unsqueeze(-1).expand(-1, -1, u.shape[-1]))
        return filled.reshape(len(u), -1), mask.repeat_interleave(self.dim, 1)


class LatentHead(ActionHead):
    """(z, v) in MARS's latent space, each in [-1, 1] through MARS's latent and scale bounds;
    decoded in the current state. The BC target is the recorded sequence's own (z, v) from the
    MARS encoder (its mean), clipped to the actor's range unless ``clip=False``."""

    name = "latent"
    needs_mars = True

    @property
    def action_dim(self) -> int:
        return int(self.mars.config.latent_dim) + 1

    def to_sequence(self, state: Tensor, action: Tensor) -> Tensor:
        z_unit, v_unit = action[:, :-1], action[:, -1]
        return self.mars.decode(state, z_unit, self.mars.scale_from_unit(v_unit))

    def targets(self, chunks, states, idx=None, clip=True):
        from grasp_mars.policies.mars.data import MarsData, encode_latents

        mars = self.mars
        idx = np.arange(len(chunks)) if idx is None else idx
        data = MarsData(chunks, states, mars.config, device="cpu")
        z, v = encode_latents(mars.cpu(), data, idx, sample=False)
        with torch.no_grad():
            z_unit = mars.unit_from_latent(torch.as_tensor(z)).numpy()
            v_unit = mars.unit_from_scale(torch.as_tensor(v)).numpy()
        target = np.concatenate([z_unit, v_unit[:, None]], axis=1).astype(np.float32)
        return (np.clip(target, -1.0, 1.0) if clip else target), None

    def batch_targets(self, action, mask, cond_states):
        mars = self.mars
        z, v = mars.encode_latents(_columns(action, mars.config.action_dim), mask, cond_states)
        z_unit, v_unit = mars.unit_from_latent(z), mars.unit_from_scale(v)
        return torch.cat([z_unit, v_unit[:, None]], 1).clamp(-1.0, 1.0), None

    def from_sequences(self, state: Tensor, seq: Tensor) -> Tensor:
        """Each sequence's (z, v) from MARS's encoder q(z | u, s, v) (its mean, and v the
        sequence's transition scale), as the BC targets are made, clipped to the actor's range;
        an encoder conditioned on later states than s_t (``encoder_states`` endpoints or
        sequence) sees s_t in their place (a proposal has no future)."""
        mars = self.mars
        b, k, c, d = seq.shape
        u = seq.reshape(b * k, c, d)
        mask = torch.ones(b * k, c, dtype=torch.bool, device=seq.device)
        n = mars.config.n_encoder_states()
        cond = state.repeat_interleave(k, 0)[:, None].expand(-1, n, -1)
        z, v = mars.encode_latents(u, mask, cond)
        z_unit = mars.unit_from_latent(z).clamp(-1.0, 1.0)
        v_unit = mars.unit_from_scale(v).clamp(-1.0, 1.0)
        return torch.cat([z_unit, v_unit[:, None]], -1).reshape(b, k, -1)

    def prior_candidates(self, action: Tensor, k: int, generator: torch.Generator) -> Tensor:
        """``k`` latents drawn from MARS's prior N(0, I), with the actor's own v."""
        b, d = action.shape
        z = torch.randn(b, k, d - 1, generator=generator).to(action)
        z_unit = self.mars.unit_from_latent(z).clamp(-1.0, 1.0)
        v_unit = action[:, None, -1:].expand(b, k, 1)
        return torch.cat([z_unit, v_unit], -1)

    def around(self, elites: Tensor, k: int, generator: torch.Generator) -> Tensor:
        """z from N(mean, std) of the elites' z (per dimension, std at least 0.02 in the actor's
        units), clipped to [-1, 1]; v the best elite's."""
        b, _, d = elites.shape
        z = elites[:, :, :-1]
        mean, std = z.mean(1, keepdim=True), z.std(1, keepdim=True, unbiased=False)
        eps = torch.randn(b, k, d - 1, generator=generator).to(elites)
        z_new = (mean + eps * std.clamp_min(0.02)).clamp(-1.0, 1.0)
        return torch.cat([z_new, elites[:, :1, -1:].expand(b, k, 1)], -1)


def _columns(action: Tensor, dim: int) -> Tensor:
    """The ``dim``-wide waypoint layout (:func:`waypoint_columns`) of ``(..., 5)`` actions."""
    from grasp_mars.control.action_space import waypoint_columns

    return action[..., waypoint_columns(dim)]


def _chunk_targets(head: ActionHead, chunks: Chunks, idx) -> tuple[np.ndarray, np.ndarray | None]:
    """A state-free head's :meth:`ActionHead.targets`, through its :meth:`batch_targets`."""
    c = chunks if idx is None else chunks.subset(idx)
    action = torch.as_tensor(c.waypoints(ACTION_DIM), dtype=torch.float32)
    target, mask = head.batch_targets(action, torch.as_tensor(c.mask), None)
    return target.numpy(), None if mask is None else mask.numpy()


HEADS: dict[str, type[ActionHead]] = {h.name: h for h in (SingleHead, SequenceHead, LatentHead)}
"""Every action head by name (the name a trained folder's train_summary records)."""
