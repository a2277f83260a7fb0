"""sfujim/TD3_BC's update (https://github.com/sfujim/TD3_BC, ``TD3_BC.py``) and replay-buffer
sample, the one copy of them in the repository: tests/test_td3bc_reference.py checks ours
against it number for number, scripts/bench.py times ours against it.

Written with only the differences that ``grasp_mars/policies/td3bc/core.py`` documents made
explicit: ``max_action`` = 1, separate actor and critic learning rates, batches passed in
instead of sampled inside ``train`` (:func:`replay_sample` is sfujim's ``ReplayBuffer.sample``),
and the masked BC term (``bc_mask``, None for sfujim's own).
"""

from __future__ import annotations

import copy

import numpy as np
import torch
import torch.nn.functional as F  # noqa: N812 (sfujim's name)


def replay_sample(state, action, next_state, reward, not_done, batch_size: int):
    """sfujim's ``ReplayBuffer.sample``: uniform indices, numpy rows as float tensors."""
    ind = np.random.randint(0, len(state), size=batch_size)
    return (
        torch.FloatTensor(state[ind]),
        torch.FloatTensor(action[ind]),
        torch.FloatTensor(next_state[ind]),
        torch.FloatTensor(reward[ind]),
        torch.FloatTensor(not_done[ind]),
    )


class SfujimTD3BC:
    """sfujim/TD3_BC's TD3_BC (init and train), max_action = 1, with given nets and lrs."""

    def __init__(
        self,
        actor,
        critic,
        actor_lr,
        critic_lr,
        discount=0.99,
        tau=0.005,
        policy_noise=0.2,
        noise_clip=0.5,
        policy_freq=2,
        alpha=2.5,
    ):
        self.actor = actor
        self.actor_target = copy.deepcopy(self.actor)
        self.actor_optimizer = torch.optim.Adam(self.actor.parameters(), lr=actor_lr)
        self.critic = critic
        self.critic_target = copy.deepcopy(self.critic)
        self.critic_optimizer = torch.optim.Adam(self.critic.parameters(), lr=critic_lr)
        self.max_action = 1.0
        self.discount = discount
        self.tau = tau
        self.policy_noise = policy_noise
        self.noise_clip = noise_clip
        self.policy_freq = policy_freq
        self.alpha = alpha
        self.total_it = 0

    def train(self, state, action, next_state, reward, not_done, bc_mask=None, stats=True):
        """sfujim's train, on a given batch; ``bc_mask`` (not in sfujim) is core.py's masked BC
        term, ``sum(m * (pi - a)^2) / sum(m)``; None is sfujim's ``F.mse_loss(pi, action)``.
        ``stats``: return the losses (False: nothing read back, as sfujim's own train)."""
        self.total_it += 1
        out = {}
        with torch.no_grad():
            noise = (torch.randn_like(action) * self.policy_noise).clamp(
                -self.noise_clip, self.noise_clip
            )
            next_action = (self.actor_target(next_state) + noise).clamp(
                -self.max_action, self.max_action
            )
            target_Q1, target_Q2 = self.critic_target(next_state, next_action)  # noqa: N806
            target_Q = torch.min(target_Q1, target_Q2)  # noqa: N806
            target_Q = reward + not_done * self.discount * target_Q  # noqa: N806
        current_Q1, current_Q2 = self.critic(state, action)  # noqa: N806
        critic_loss = F.mse_loss(current_Q1, target_Q) + F.mse_loss(current_Q2, target_Q)
        self.critic_optimizer.zero_grad()
        critic_loss.backward()
        self.critic_optimizer.step()
        if stats:
            out["critic_loss"] = critic_loss.item()
            out["q_mean"] = current_Q1.mean().item()
            out["target_q_mean"] = target_Q.mean().item()
        if self.total_it % self.policy_freq == 0:
            pi = self.actor(state)
            Q = self.critic.Q1(state, pi)  # noqa: N806
            lmbda = self.alpha / Q.abs().mean().detach()
            if bc_mask is None:
                bc = F.mse_loss(pi, action)
            else:
                bc = ((pi - action) ** 2 * bc_mask).sum() / bc_mask.sum()
            actor_loss = -lmbda * Q.mean() + bc
            self.actor_optimizer.zero_grad()
            actor_loss.backward()
            self.actor_optimizer.step()
            for param, target_param in zip(
                self.critic.parameters(), self.critic_target.parameters(), strict=True
            ):
                target_param.data.copy_(self.tau * param.data + (1 - self.tau) * target_param.data)
            for param, target_param in zip(
                self.actor.parameters(), self.actor_target.parameters(), strict=True
            ):
                target_param.data.copy_(self.tau * param.data + (1 - self.tau) * target_param.data)
            if stats:
                out |= {"actor_loss": actor_loss.item(), "bc_loss": bc.item(),
                        "lambda": lmbda.item()}  # fmt: skip
        return out
