"""MARS: a conditional VAE over 16-step action sequences (paper section 4.1-4.2, App. B).

Layout (HyAR's, which the paper builds on)::

    encoder q(z | u, s_cond, v):  relu(W_s [s_cond, v]) * relu(W_u [u * mask, mask])
                                  -> relu(256) -> mean, log_std (clamped to (-4, 15))
    decoder p(u | z, s_t, v):     relu(W_s [s_t, v]) * relu(W_z z)       (element-wise product)
                                  -> p_psi0: relu(256) -> relu(256)      (shared trunk)
                                  -> g_psi1: linear -> u_hat (16 x 3)    (reconstruction)
                                  -> h_psi2: relu(256) -> linear -> delta_hat (512)
                                                        (cascaded: fed by the trunk's output)

Loss (Eq. 8 = Eq. 4 + beta * Eq. 7), per sample and averaged over the batch, as the paper
writes it: the squared L2 norm of the masked sequence error ||u_hat - u||^2, plus kl_weight *
the KL summed over the latent dimensions, plus beta * ||delta_hat - delta|| (the L2 norm, not
squared: Eq. 7), over the samples that have a next observation. delta = s_{t+c} - s_t in
normalised state units; ``info`` holds the unweighted terms (recon, kl, dyn), and
``grasp-mars-analyze-mars`` reports the held-out dyn term in the same convention.

The states are normalised with dataset statistics kept as buffers; actions, already normalised
to [-1, 1], are standardised per waypoint and coordinate with the dataset's mean and std (also
buffers) so that the reconstruction error is in standard units: a random policy's sequences vary
little around their template, and in raw units the KL term (weight 0.5) wins and the posterior
collapses (measured: under 1 nat of KL).

v (Eq. 3) is ``sum_i |a_{i+1} - a_i| / ((c - 1) * B)`` where ``|.|`` is the mean absolute
change over the hand target's three dimensions (so each term is at most B and v lies in
[0, 1]); only pairs of executed waypoints count, padding never does. A model with the gripper
command or the yaw in its waypoints (``action_dim`` 4 or 5) leaves them out of v: v is the
scale of the arm's motion, which the paper conditions on so that a smooth path decodes smooth,
while the command is a two-valued switch whose one or two changes per sequence would add the
same jump to every grasp's v and say nothing about the path (and a yaw is not a distance).

With ``robot_state`` the state is ``[embedding, robot state]`` (the hand position, its yaw for
a model whose waypoints carry one, and the gripper's width, normalised like the rest); state
dropout applies to the embedding only, so the decoder always knows whether the hand holds
something.

The per-dimension latent bounds (the 2nd-98th percentile of encoded z on the training chunks)
are buffers too: :meth:`MarsPolicy.decode` maps a policy's [-1, 1] output into them.
"""

from __future__ import annotations

import numpy as np
import torch
import torch.nn.functional as Fn
from torch import Tensor, nn

from grasp_mars.constants import HAND_DIM
from grasp_mars.control.action_space import robot_state_of, waypoint_columns
from grasp_mars.data import features as F
from grasp_mars.policies.base import GraspMarsPolicy
from grasp_mars.policies.mars.configuration_mars import MarsConfig

STD_EPS = 1e-3


def transition_scale(u: Tensor, mask: Tensor | None = None, bound: float = 2.0) -> Tensor:
    """Eq. 3: ``(B, c, d)`` sequences (and ``(B, c)`` executed masks) -> v ``(B,)`` in [0, 1]."""
    c = u.shape[1]
    u = u[..., :HAND_DIM]  # the hand's path (a gripper command is not motion)
    step = (u[:, 1:] - u[:, :-1]).abs().mean(dim=-1)  # (B, c-1)
    if mask is not None:
        m = mask.to(u.dtype)
        step = step * (m[:, 1:] * m[:, :-1])
    return (step.sum(dim=1) / ((c - 1) * bound)).clamp(0.0, 1.0)


def dynamics_error(delta_hat: Tensor, delta: Tensor, has_next: Tensor) -> Tensor:
    """Eq. 7: the mean L2 norm (not squared) of ``delta_hat - delta`` ``(B, S)`` over the
    samples with a next observation (``has_next (B,)``); 0 when none has one."""
    has = has_next.to(delta.dtype)
    return ((delta_hat - delta).norm(dim=-1) * has).sum() / has.sum().clamp_min(1.0)


def kl_divergence(mean: Tensor, log_std: Tensor) -> Tensor:
    """KL(N(mean, exp(log_std)^2) || N(0, I)) per sample, summed over dimensions."""
    return 0.5 * (mean.pow(2) + torch.exp(2 * log_std) - 1.0 - 2 * log_std).sum(dim=-1)


def masked_action_stats(
    actions: torch.Tensor, mask: torch.Tensor
) -> tuple[torch.Tensor, torch.Tensor]:
    """Mean and variance ``(c, d)`` of chunks' waypoints ``actions (N, c, d)`` per index and
    channel, over the executed ones (``mask (N, c)``) only: what MARS standardises by."""
    m = mask.unsqueeze(-1).to(actions.dtype)
    n = m.sum(0).clamp_min(1.0)
    mean = (actions * m).sum(0) / n
    return mean, ((actions - mean) ** 2 * m).sum(0) / n


class MarsPolicy(GraspMarsPolicy):
    """The MARS VAE as a lerobot PreTrainedPolicy (an action decoder, not a controller: the
    TD3-BC policy picks z and v, :meth:`decode` turns them into a sequence)."""

    config_class = MarsConfig
    name = "mars"

    def __init__(self, config: MarsConfig, dataset_stats=None, dataset_meta=None, **kwargs):
        super().__init__(config)
        c = self.config = config
        h, n_v, d = c.hidden_dim, int(c.use_scale), c.input_dim
        self.register_buffer("state_mean", torch.zeros(d))
        self.register_buffer("state_std", torch.ones(d))
        self.register_buffer("action_mean", torch.zeros(c.horizon, c.action_dim))
        self.register_buffer("action_std", torch.ones(c.horizon, c.action_dim))
        self.register_buffer("latent_low", -torch.ones(c.latent_dim))
        self.register_buffer("latent_high", torch.ones(c.latent_dim))
        self.register_buffer("scale_low", torch.zeros(1))
        self.register_buffer("scale_high", torch.ones(1))
        # encoder q_phi
        self.enc_cond = nn.Linear(c.n_encoder_states() * d + n_v, h)
        self.enc_action = nn.Linear(c.horizon * (c.action_dim + 1), h)
        self.enc_hidden = nn.Linear(h, h)
        self.enc_mean = nn.Linear(h, c.latent_dim)
        self.enc_log_std = nn.Linear(h, c.latent_dim)
        # decoder p_psi
        self.dec_cond = nn.Linear(d + n_v, h)
        self.dec_latent = nn.Linear(c.latent_dim, h)
        self.trunk = nn.Sequential(nn.Linear(h, h), nn.ReLU(), nn.Linear(h, h), nn.ReLU())
        self.recon_head = nn.Linear(h, c.horizon * c.action_dim)
        self.dynamics_head = (
            nn.Sequential(nn.Linear(h, h), nn.ReLU(), nn.Linear(h, d)) if c.use_dynamics else None
        )
        self._seen: dict[int, tuple[Tensor, Tensor, Tensor]] = {}
        """lerobot-train: each chunk trained on, by frame index (its latent bounds' data)."""
        if dataset_meta is not None:  # lerobot's make_policy, training on a dataset
            self.from_lerobot_dataset(dataset_meta, dataset_stats)

    def from_lerobot_dataset(self, dataset_meta, dataset_stats) -> None:
        """Check that lerobot-train reads the chunk view and take its statistics
        (:func:`~grasp_mars.policies.lerobot_train.view_statistics`; a loaded model keeps its
        own)."""
        from grasp_mars.policies import lerobot_train as lt

        c = self.config
        lt.check_training_data(c, dataset_meta)
        if c.pretrained_path:
            return
        stats = lt.view_statistics(dataset_meta, c.robot_state, c.yaw)
        self.set_state_normalization(stats["state_mean"], stats["state_std"])
        mean, var = (t.numpy() for t in masked_action_stats(stats["action"], stats["executed"]))
        if mean.shape[0] != c.horizon:
            raise ValueError(
                f"the chunk view's chunks have {mean.shape[0]} waypoints, MARS {c.horizon}"
            )
        cols = waypoint_columns(c.action_dim)
        mean, var = mean[:, cols], var[:, cols]
        if c.standardize_actions == "global":
            var = np.full_like(var, var.mean())
        self.set_action_normalization(mean, np.sqrt(var))

    # ---- statistics ------------------------------------------------------------------
    def set_state_normalization(self, mean, std) -> None:
        self.state_mean.copy_(torch.as_tensor(mean, dtype=torch.float32))
        self.state_std.copy_(torch.as_tensor(std, dtype=torch.float32).clamp_min(STD_EPS))

    def set_action_normalization(self, mean, std) -> None:
        """Per waypoint and coordinate statistics of the dataset's sequences (used when
        ``standardize_actions``)."""
        self.action_mean.copy_(torch.as_tensor(mean, dtype=torch.float32))
        self.action_std.copy_(
            torch.as_tensor(std, dtype=torch.float32).clamp_min(self.config.action_std_floor)
        )

    def standardize_action(self, u: Tensor) -> Tensor:
        if self.config.standardize_actions == "none":
            return u
        return (u - self.action_mean) / self.action_std

    def unstandardize_action(self, u: Tensor) -> Tensor:
        if self.config.standardize_actions == "none":
            return u
        return u * self.action_std + self.action_mean

    def set_bounds(self, latent_low, latent_high, scale_low, scale_high) -> None:
        self.latent_low.copy_(torch.as_tensor(latent_low, dtype=torch.float32))
        self.latent_high.copy_(torch.as_tensor(latent_high, dtype=torch.float32))
        self.scale_low.fill_(float(scale_low))
        self.scale_high.fill_(float(scale_high))

    def normalize_state(self, s: Tensor) -> Tensor:
        return (s - self.state_mean) / self.state_std

    def _drop(self, s_norm: Tensor) -> Tensor:
        """Dropout on the embedding's part of normalised states ``(..., input_dim)``."""
        p, d = self.config.state_dropout, self.config.state_dim
        if not self.config.robot_state:
            return Fn.dropout(s_norm, p, self.training)
        return torch.cat([Fn.dropout(s_norm[..., :d], p, self.training), s_norm[..., d:]], -1)

    def _cond(self, s_norm: Tensor, v: Tensor | None) -> Tensor:
        if not self.config.use_scale:
            return s_norm
        if v is None:
            raise ValueError("this MARS model is conditioned on v; pass the scale")
        return torch.cat([s_norm, v.reshape(-1, 1).to(s_norm.dtype)], dim=-1)

    # ---- encoder ---------------------------------------------------------------------
    def encode(
        self, u: Tensor, mask: Tensor, cond_states: Tensor, v: Tensor | None = None
    ) -> tuple[Tensor, Tensor]:
        """``u (B, c, d)``, ``mask (B, c)``, ``cond_states (B, n, state_dim)`` raw -> (mean,
        log_std) of q(z | u, s, v). Padded steps are zeroed, so their values never matter."""
        m = mask.to(u.dtype)
        u_in = torch.cat([(self.standardize_action(u) * m.unsqueeze(-1)).flatten(1), m], dim=-1)
        s = self._drop(self.normalize_state(cond_states)).flatten(1)
        x = Fn.relu(self.enc_cond(self._cond(s, v))) * Fn.relu(self.enc_action(u_in))
        x = Fn.relu(self.enc_hidden(x))
        log_std = self.enc_log_std(x).clamp(self.config.log_std_min, self.config.log_std_max)
        return self.enc_mean(x), log_std

    @torch.no_grad()
    def encode_latents(
        self,
        u: Tensor,
        mask: Tensor,
        cond_states: Tensor,
        generator: torch.Generator | None = None,
    ) -> tuple[Tensor, Tensor]:
        """The latent z of each recorded sequence (the encoder's mean, or with ``generator`` a
        sample of q(z | u, s, v)) and its transition scale v: ``(B, latent_dim)``, ``(B,)``."""
        v = transition_scale(u, mask, self.config.scale_bound)
        mean, log_std = self.encode(u, mask, cond_states, v if self.config.use_scale else None)
        if generator is not None:
            noise = torch.randn(mean.shape, generator=generator, device=mean.device)
            mean = mean + noise * log_std.exp()
        return mean, v

    # ---- decoder ---------------------------------------------------------------------
    def decoder_features(self, state: Tensor, z: Tensor, v: Tensor | None = None) -> Tensor:
        """Output of the shared trunk p_psi0 for raw states ``(B, state_dim)`` and latents
        ``(B, latent_dim)``, or ``n`` latents per state ``(B * n, latent_dim)`` (row-major: the
        candidates of one state), whose state's part of the condition is computed once."""
        s = self._drop(self.normalize_state(state))
        b, rows = len(state), len(z)
        if rows == b:
            x = Fn.relu(self.dec_cond(self._cond(s, v)))
        elif b and rows % b == 0:  # W [s, v] = W_s s + w_v v, W_s s once per state
            w, d = self.dec_cond.weight, s.shape[-1]
            h = Fn.linear(s, w[:, :d]).repeat_interleave(rows // b, 0) + self.dec_cond.bias
            if self.config.use_scale:
                if v is None:
                    raise ValueError("this MARS model is conditioned on v; pass the scale")
                h = h + Fn.linear(v.reshape(-1, 1).to(h.dtype), w[:, d:])
            x = Fn.relu(h)
        else:
            raise ValueError(f"{rows} latents for {b} states: need as many, or n per state")
        return self.trunk(x * Fn.relu(self.dec_latent(z)))

    def decode_latent(
        self, state: Tensor, z: Tensor, v: Tensor | None = None
    ) -> tuple[Tensor, Tensor | None]:
        """(u_hat ``(B, c, d)`` in action units, delta_hat ``(B, state_dim)`` normalised, or
        None)."""
        feat = self.decoder_features(state, z, v)
        u_hat = self.recon_head(feat).reshape(-1, self.config.horizon, self.config.action_dim)
        u_hat = self.unstandardize_action(u_hat)
        delta = self.dynamics_head(feat) if self.dynamics_head is not None else None
        return u_hat, delta

    def latent_from_unit(self, z_unit: Tensor) -> Tensor:
        """Map [-1, 1] per dimension onto the stored latent bounds (HyAR's mapping)."""
        half = (self.latent_high - self.latent_low) / 2
        return z_unit * half + (self.latent_high + self.latent_low) / 2

    def unit_from_latent(self, z: Tensor) -> Tensor:
        """Inverse of :meth:`latent_from_unit` (not clipped: outside the bounds is beyond +-1)."""
        half = (self.latent_high - self.latent_low) / 2
        return (z - (self.latent_high + self.latent_low) / 2) / half.clamp_min(1e-6)

    def unit_from_scale(self, v: Tensor) -> Tensor:
        """Inverse of :meth:`scale_from_unit` (not clipped)."""
        half = (self.scale_high - self.scale_low) / 2
        return (v - (self.scale_high + self.scale_low) / 2) / half.clamp_min(1e-6)

    def scale_from_unit(self, v_unit: Tensor) -> Tensor:
        half = (self.scale_high - self.scale_low) / 2
        return v_unit * half + (self.scale_high + self.scale_low) / 2

    def decode(self, state: Tensor, z_unit: Tensor, v: Tensor | None = None) -> Tensor:
        """A policy's output -> the ``(B, c, d)`` sequence in [-1, 1] (``(B * n, c, d)`` for
        ``n`` latents per state, :meth:`decoder_features`).

        ``z_unit`` in [-1, 1]^latent_dim is mapped into the latent bounds; ``v`` is the raw
        transition scale in [0, 1] (ignored by a model without the scale condition)."""
        z = self.latent_from_unit(z_unit.clamp(-1.0, 1.0))
        if not self.config.use_scale:
            v = None
        feat = self.decoder_features(state, z, v)  # (the dynamics head is not needed to act)
        u_hat = self.recon_head(feat).reshape(-1, self.config.horizon, self.config.action_dim)
        return self.unstandardize_action(u_hat).clamp(-1.0, 1.0)

    # ---- training --------------------------------------------------------------------
    def forward(self, batch: dict[str, Tensor], sample: bool = True) -> tuple[Tensor, dict]:
        """L_MARS of a batch: ``action (B, c, d)``, ``action_mask (B, c)``, ``cond_states (B, n,
        S)``, ``state (B, S)``, ``next_state (B, S)``, ``has_next (B,)`` (raw states), or a
        ``lerobot-train`` batch of the chunk view (:meth:`view_batch`)."""
        if "cond_states" not in batch:
            batch = self.view_batch(batch)
        cfg = self.config
        u, mask = batch["action"], batch["action_mask"].to(batch["action"].dtype)
        v = transition_scale(u, mask, cfg.scale_bound) if cfg.use_scale else None
        mean, log_std = self.encode(u, mask, batch["cond_states"], v)
        z = mean + torch.randn_like(mean) * log_std.exp() if sample else mean
        u_hat, delta_hat = self.decode_latent(batch["state"], z, v)
        m3 = mask.unsqueeze(-1).expand_as(u).to(u.dtype)
        sq = (self.standardize_action(u_hat) - self.standardize_action(u)) ** 2 * m3
        recon = sq.flatten(1).sum(-1).mean()  # Eq. 4: squared L2 norm of the sequence error
        kl = kl_divergence(mean, log_std).mean()  # summed over the latent dimensions
        loss = recon + cfg.kl_weight * kl
        dyn = torch.zeros((), device=u.device)
        if delta_hat is not None:
            delta = self.normalize_state(batch["next_state"]) - self.normalize_state(batch["state"])
            dyn = dynamics_error(delta_hat, delta, batch["has_next"])
            loss = loss + cfg.dynamics_weight * dyn
        return loss, {
            "loss": loss.item(),
            "recon": recon.item(),
            "kl": kl.item(),
            "dyn": dyn.item(),
        }

    def view_batch(self, batch: dict[str, Tensor]) -> dict[str, Tensor]:
        """A chunk-view batch (:mod:`grasp_mars.policies.lerobot_train`) as :meth:`forward`'s
        own; in training, remembers its chunks for the latent bounds (:meth:`seen_bounds`)."""
        from grasp_mars.data.chunk_view import ACTION_IS_PAD
        from grasp_mars.policies import lerobot_train as lt

        if ACTION_IS_PAD not in batch:
            raise ValueError(
                "MARS trains on the chunk view of an encoded dataset (grasp-mars-export-lerobot "
                f"--view=chunks); this batch has no {ACTION_IS_PAD!r}"
            )
        c = self.config
        state, next_state = lt.pair_states(batch, c.robot_state, c.yaw)
        u = batch[F.ACTION][..., waypoint_columns(c.action_dim)].to(state)
        mask = lt.executed_mask(batch)
        if self.training and "index" in batch:  # copies: a view would keep the whole batch
            for j, i in enumerate(batch["index"].reshape(-1).tolist()):
                self._seen[int(i)] = (u[j].detach().clone(), mask[j].clone(),
                                      state[j].detach().clone())  # fmt: skip
        return {
            "action": u,
            "action_mask": mask,
            "cond_states": state[:, None],
            "state": state,
            "next_state": next_state,
            "has_next": ~lt.done_of(batch),
        }

    @torch.no_grad()
    def seen_bounds(self, seed: int = 0) -> None:
        """The latent and scale bounds from the chunks lerobot-train has trained on, as
        grasp-mars-train's last step sets them from every training chunk: percentiles of latents
        sampled from q(z | u, s, v), in eval mode."""
        if not self._seen:
            return
        keys = sorted(self._seen)
        u, mask, state = (torch.stack([self._seen[k][i] for k in keys]) for i in range(3))
        was = self.training
        self.eval()
        gen = torch.Generator(device=u.device).manual_seed(seed)
        z, v = self.encode_latents(u, mask, state[:, None], gen)
        self.train(was)
        lo, hi = self.config.latent_percentiles
        z, v = z.cpu().numpy(), v.cpu().numpy()
        self.set_bounds(
            np.percentile(z, lo, axis=0), np.percentile(z, hi, axis=0),
            np.percentile(v, lo), np.percentile(v, hi),
        )  # fmt: skip

    def _save_pretrained(self, save_directory) -> None:
        self.seen_bounds()
        super()._save_pretrained(save_directory)

    # ---- lerobot policy API ----------------------------------------------------------
    def input_state(self, batch: dict[str, Tensor]) -> Tensor:
        """The state MARS reads from a batch: ``observation.environment_state``, with
        ``observation.state`` appended for a model with ``robot_state``."""
        s = batch[F.ENV_STATE]
        if not self.config.robot_state:
            return s
        if F.STATE not in batch:
            raise ValueError(f"this MARS model reads the robot's state, the batch needs {F.STATE}")
        return torch.cat([s, robot_state_of(batch[F.STATE], self.config.yaw).to(s)], -1)

    @torch.no_grad()
    def predict_action_chunk(self, batch: dict[str, Tensor], **kwargs) -> Tensor:
        """Decode ``batch["latent"]`` (in [-1, 1]) and ``batch["scale"]`` at
        ``batch["observation.environment_state"]`` (and ``batch["observation.state"]`` with
        ``robot_state``) into ``(B, c, d)`` sequences."""
        return self.decode(self.input_state(batch), batch["latent"], batch.get("scale"))

    def select_action(self, batch: dict[str, Tensor], **kwargs) -> Tensor:
        raise NotImplementedError(
            "MARS is an action decoder; train a mars_td3bc policy on it to act"
        )
