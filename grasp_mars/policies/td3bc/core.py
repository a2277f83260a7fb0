"""TD3+BC (Fujimoto & Gu 2021), as a short diff against sfujim/TD3_BC's ``TD3_BC.py``.

Same as there: twin critics, target policy smoothing (noise 0.2 clipped to 0.5), delayed actor
and target updates (every 2 critic updates), Polyak averaging with tau, and the actor loss
``-lambda * mean Q1(s, pi(s)) + MSE(pi(s), a)`` with ``lambda = alpha / mean|Q1(s, pi(s))|``
(detached), alpha = 2.5. Different from there:

* actions live in [-1, 1] (``max_action`` = 1), the actor ends in tanh;
* separate actor and critic learning rates (the MARS paper's App. B: 1e-4 and 3e-4);
* ``bc_mask`` (optional, ``(B, action_dim)``): the BC term of the multi-step head ignores
  the padded steps of a cut sequence;
* the update works on given tensors, not on a replay buffer object, and returns its losses
  and Q statistics for the log.
"""

from __future__ import annotations

import copy

import torch
import torch.nn.functional as Fn
from torch import Tensor, nn


def mlp(inp: int, hidden: list[int], out: int) -> nn.Sequential:
    layers: list[nn.Module] = []
    for h in hidden:
        layers += [nn.Linear(inp, h), nn.ReLU()]
        inp = h
    layers.append(nn.Linear(inp, out))
    return nn.Sequential(*layers)


class Actor(nn.Module):
    def __init__(self, state_dim: int, action_dim: int, hidden: list[int]):
        super().__init__()
        self.net = mlp(state_dim, hidden, action_dim)

    def forward(self, state: Tensor) -> Tensor:
        return torch.tanh(self.net(state))


class Critic(nn.Module):
    """Twin Q networks ``Q1, Q2 (s, a)``."""

    def __init__(self, state_dim: int, action_dim: int, hidden: list[int]):
        super().__init__()
        self.q1 = mlp(state_dim + action_dim, hidden, 1)
        self.q2 = mlp(state_dim + action_dim, hidden, 1)

    def forward(self, state: Tensor, action: Tensor) -> tuple[Tensor, Tensor]:
        sa = torch.cat([state, action], 1)
        return self.q1(sa), self.q2(sa)

    def Q1(self, state: Tensor, action: Tensor) -> Tensor:  # noqa: N802 (sfujim's name)
        return self.q1(torch.cat([state, action], 1))


def bc_lambda(q: Tensor, alpha: float) -> Tensor:
    """``alpha / mean|Q|``, detached (TD3+BC's normalisation of the Q term)."""
    return alpha / q.abs().mean().detach()


def min_q(values) -> Tensor:
    """The elementwise min over a critic's heads (sfujim's ``min(Q1, Q2)`` for twins)."""
    return torch.stack(tuple(values)).min(0).values


def target_noise(action: Tensor, policy_noise: float, noise_clip: float) -> Tensor:
    """Target policy smoothing noise: N(0, policy_noise) clipped to +-noise_clip."""
    return (torch.randn_like(action) * policy_noise).clamp(-noise_clip, noise_clip)


@torch.no_grad()
def soft_update(target: nn.Module, source: nn.Module, tau: float) -> None:
    """Polyak averaging: ``target <- tau * source + (1 - tau) * target`` (one fused lerp)."""
    tps, sps = list(target.parameters()), list(source.parameters())
    if len(tps) != len(sps):
        raise ValueError("target and source have different parameters")
    torch._foreach_lerp_(tps, sps, tau)


class TD3BC:
    """The networks, their targets and optimisers, and :meth:`train` (one update)."""

    def __init__(
        self,
        actor: Actor,
        critic: Critic,
        actor_lr: float | None,
        critic_lr: float,
        discount: float = 0.99,
        tau: float = 0.005,
        policy_noise: float = 0.2,
        noise_clip: float = 0.5,
        policy_freq: int = 2,
        alpha: float = 2.5,
    ):
        self.actor = actor
        self.actor_target = copy.deepcopy(actor).requires_grad_(False)
        # foreach: one fused kernel per step over all parameters (torch defaults to it on CUDA)
        # (None: the actor is stepped by someone else's optimiser, lerobot-train's)
        self.actor_optimizer = (
            torch.optim.Adam(self.actor.parameters(), lr=actor_lr, foreach=True)
            if actor_lr is not None
            else None
        )
        self.critic = critic
        self.critic_target = copy.deepcopy(critic).requires_grad_(False)
        self.critic_optimizer = torch.optim.Adam(
            self.critic.parameters(), lr=critic_lr, foreach=True
        )
        self.discount, self.tau = discount, tau
        self.policy_noise, self.noise_clip = policy_noise, noise_clip
        self.policy_freq, self.alpha = policy_freq, alpha
        self.total_it = 0

    def critic_update(
        self,
        state: Tensor,
        action: Tensor,
        next_state: Tensor,
        reward: Tensor,
        not_done: Tensor,
        stats: bool = True,
    ) -> dict:
        """The critic's step of one update (counted in ``total_it``); its loss and Q statistics
        when ``stats``."""
        self.total_it += 1
        with torch.no_grad():
            noise = target_noise(action, self.policy_noise, self.noise_clip)
            next_action = (self.actor_target(next_state) + noise).clamp(-1.0, 1.0)
            # the min over the critic's heads (sfujim's twins; a grasp-map critic may have more)
            target_q = reward + not_done * self.discount * min_q(
                self.critic_target(next_state, next_action)
            )
        current = self.critic(state, action)
        current_q1 = current[0]
        critic_loss = sum(Fn.mse_loss(q, target_q) for q in current)
        self.critic_optimizer.zero_grad()
        critic_loss.backward()
        self.critic_optimizer.step()
        if not stats:
            return {}
        vals = torch.stack(
            [critic_loss.detach(), current_q1.mean(), current_q1.max(), target_q.mean()]
        ).tolist()  # one sync for the log's numbers
        return dict(zip(("critic_loss", "q_mean", "q_max", "target_q_mean"), vals, strict=True))

    def actor_due(self) -> bool:
        """Whether this update (the last :meth:`critic_update`) also steps the actor."""
        return self.total_it % self.policy_freq == 0

    def actor_loss(
        self, state: Tensor, action: Tensor, bc_mask: Tensor | None = None
    ) -> tuple[Tensor, Tensor, Tensor]:
        """``(actor loss, its BC term, lambda)``: ``-lambda * mean Q1(s, pi(s)) + BC``."""
        pi = self.actor(state)
        q = self.critic.Q1(state, pi)
        lmbda = bc_lambda(q, self.alpha)
        if bc_mask is None:
            bc = Fn.mse_loss(pi, action)
        else:
            m = bc_mask.to(pi.dtype)
            bc = ((pi - action) ** 2 * m).sum() / m.sum().clamp_min(1.0)
        return -lmbda * q.mean() + bc, bc, lmbda

    def update_targets(self) -> None:
        """Polyak averaging of both targets (after an actor step)."""
        soft_update(self.critic_target, self.critic, self.tau)
        soft_update(self.actor_target, self.actor, self.tau)

    def train(
        self,
        state: Tensor,
        action: Tensor,
        next_state: Tensor,
        reward: Tensor,
        not_done: Tensor,
        bc_mask: Tensor | None = None,
        stats: bool = True,
    ) -> dict:
        """One update: the critic's step, then every ``policy_freq``-th the actor's and the
        targets'. Returns losses and Q statistics when ``stats`` (off between log lines:
        reading numbers back costs a sync per step). ``lerobot-train`` runs the same three
        steps through the policy (:meth:`TD3BCPolicy.forward` and ``update``)."""
        info = self.critic_update(state, action, next_state, reward, not_done, stats)
        if self.actor_due():
            actor_loss, bc, lmbda = self.actor_loss(state, action, bc_mask)
            self.actor_optimizer.zero_grad()
            actor_loss.backward()
            self.actor_optimizer.step()
            self.update_targets()
            if stats:
                vals = torch.stack([actor_loss.detach(), bc.detach(), lmbda]).tolist()
                info |= dict(zip(("actor_loss", "bc_loss", "lambda"), vals, strict=True))
        return info

    def state_dict(self) -> dict:
        return {
            "actor_optimizer": self.actor_optimizer.state_dict(),
            "critic_optimizer": self.critic_optimizer.state_dict(),
            "actor_target": self.actor_target.state_dict(),
            "critic_target": self.critic_target.state_dict(),
            "total_it": self.total_it,
        }

    def load_state_dict(self, state: dict) -> None:
        self.actor_optimizer.load_state_dict(state["actor_optimizer"])
        self.critic_optimizer.load_state_dict(state["critic_optimizer"])
        self.actor_target.load_state_dict(state["actor_target"])
        self.critic_target.load_state_dict(state["critic_target"])
        self.total_it = state["total_it"]
