"""Known answers for the MARS loss (L_MARS = L_VAE + beta * L_dy, paper Eq. 4, 7, 8).

A tiny model whose weights are all zero except the output biases has a constant posterior
(mean, log sigma) and constant decoder outputs (u_hat, delta_hat), so every term of
``MarsPolicy.forward(batch, sample=False)`` can be written down by hand. A second test checks
the same formulas on random weights from the module's own sub-outputs (``encode``,
``decode_latent``), including the reparameterised sample."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from grasp_mars.policies.mars import MarsConfig, MarsPolicy

C, D, S, L = 3, 2, 2, 2  # horizon, action dim, state dim, latent dim

U = [[[0.5, -0.5], [0.1, 0.2], [0.3, 0.3]], [[0.0, 0.0], [1.0, 1.0], [-1.0, 1.0]]]
MASK = [[True, True, False], [True, True, True]]  # sample 0's last waypoint is padding
U_HAT = [0.2, 0.0, 0.0, 0.1, 0.5, 0.5]  # recon_head bias: u_hat in standard units
MEAN, LOG_STD = [0.5, -1.0], [0.0, math.log(2.0)]  # posterior (enc_mean / enc_log_std biases)
DELTA_HAT = [-1.0, -1.0]  # dynamics head's last bias
STATE_MEAN, STATE_STD = [1.0, 0.0], [2.0, 1.0]
STATE = [[1.0, 0.0], [3.0, 1.0]]  # normalised: [0, 0], [1, 1]
NEXT = [[5.0, 3.0], [3.0, 1.0]]  # normalised: [2, 3], [1, 1] -> delta [2, 3], [0, 0]
HAS_NEXT = [True, False]

# by hand: squared errors over executed waypoints, sample 0: .09 + .25 + .01 + .01 = .36,
# sample 1: .04 + 0 + 1 + .81 + 2.25 + .25 = 4.35 (10 executed coordinates in all)
SQ = (0.36, 4.35)
# KL = 0.5 * sum(mu^2 + sigma^2 - 1 - log sigma^2) = 0.5 * (0.25 + (1 + 4 - 1 - 2 ln 2))
KL = 0.5 * (0.25 + 4.0 - 2.0 * math.log(2.0))
# sample 0: delta_hat - delta = [-3, -4], L2 norm 5 (Eq. 7, not its square); sample 1 has no s'
DYN_L2 = 5.0


def _config(**kw) -> MarsConfig:
    base = dict(horizon=C, action_dim=D, state_dim=S, latent_dim=L, hidden_dim=4)
    return MarsConfig(**(base | kw))


def _known_model(cfg: MarsConfig) -> MarsPolicy:
    model = MarsPolicy(cfg).eval()
    with torch.no_grad():
        for p in model.parameters():
            p.zero_()
        model.enc_mean.bias.copy_(torch.tensor(MEAN))
        model.enc_log_std.bias.copy_(torch.tensor(LOG_STD))
        model.recon_head.bias.copy_(torch.tensor(U_HAT))
        if model.dynamics_head is not None:
            model.dynamics_head[-1].bias.copy_(torch.tensor(DELTA_HAT))
    model.set_state_normalization(torch.tensor(STATE_MEAN), torch.tensor(STATE_STD))
    return model


def _batch(cfg: MarsConfig) -> dict:
    g = torch.Generator().manual_seed(0)
    return {
        "action": torch.tensor(U),
        "action_mask": torch.tensor(MASK),
        "cond_states": torch.randn(2, cfg.n_encoder_states(), S, generator=g),
        "state": torch.tensor(STATE),
        "next_state": torch.tensor(NEXT),
        "has_next": torch.tensor(HAS_NEXT),
    }


def _check(info: dict, loss: torch.Tensor, want: dict) -> None:
    for key in ("recon", "kl", "dyn"):
        assert info[key] == pytest.approx(want[key], rel=1e-6, abs=1e-7), key
    assert info["loss"] == pytest.approx(want["loss"], rel=1e-6)
    assert loss.item() == pytest.approx(want["loss"], rel=1e-6)


def test_known_answer_paper_sums():
    """The paper's sums: per-sample squared L2 recon, summed KL, L2 norm of the residual."""
    cfg = _config(standardize_actions="none")
    model = _known_model(cfg)
    loss, info = model(_batch(cfg), sample=False)
    recon, dyn = sum(SQ) / 2, DYN_L2  # means over the batch / over the chunks with an s'
    want = dict(recon=recon, kl=KL, dyn=dyn, loss=recon + 0.5 * KL + 5.0 * dyn)
    _check(info, loss, want)
    assert info["loss"] == pytest.approx(2.355 + 0.5 * 1.4318528 + 25.0, rel=1e-6)


def test_weights_and_ablations():
    """kl_weight and dynamics_weight scale their terms once; use_dynamics=false drops L_dy."""
    cfg = _config(standardize_actions="none", kl_weight=2.0, dynamics_weight=0.25)
    loss, info = _known_model(cfg)(_batch(cfg), sample=False)
    recon = sum(SQ) / 2
    _check(info, loss, dict(recon=recon, kl=KL, dyn=DYN_L2, loss=recon + 2 * KL + 0.25 * DYN_L2))
    cfg = _config(standardize_actions="none", use_dynamics=False, use_scale=False)
    loss, info = _known_model(cfg)(_batch(cfg), sample=False)
    _check(info, loss, dict(recon=recon, kl=KL, dyn=0.0, loss=recon + 0.5 * KL))


def test_reconstruction_is_in_standard_units():
    """With per-dim action statistics the recon error is ((u_hat - u) / std)^2, masked."""
    cfg = _config(standardize_actions="per_dim")
    model = _known_model(cfg)
    a_mean = torch.tensor([[0.1, -0.2], [0.0, 0.3], [0.2, 0.2]])
    a_std = torch.tensor([[0.5, 2.0], [1.0, 0.25], [4.0, 0.5]])
    model.set_action_normalization(a_mean, a_std)
    loss, info = model(_batch(cfg), sample=False)
    u, m = np.array(U), np.array(MASK)[..., None]
    u_std = (u - a_mean.numpy()) / a_std.numpy()
    sq = (np.array(U_HAT).reshape(C, D) - u_std) ** 2 * m  # u_hat's standard units = the bias
    recon = sq.reshape(2, -1).sum(-1).mean()
    _check(info, loss, dict(recon=recon, kl=KL, dyn=DYN_L2, loss=recon + 0.5 * KL + 5 * DYN_L2))


@pytest.mark.parametrize("sample", [False, True])
def test_random_weights_match_the_formulas_on_sub_outputs(sample):
    """Random weights: forward's terms equal Eq. 4/7/8 computed here from encode/decode_latent."""
    cfg = _config(state_dim=5, latent_dim=3, hidden_dim=16)
    torch.manual_seed(0)
    model = MarsPolicy(cfg).eval()
    model.set_state_normalization(torch.randn(5), torch.rand(5) + 0.5)
    model.set_action_normalization(torch.randn(C, D) * 0.1, torch.rand(C, D) + 0.2)
    g = torch.Generator().manual_seed(1)
    n = 6
    mask = torch.rand(n, C, generator=g) > 0.3
    mask[:, 0] = True
    b = {
        "action": torch.rand(n, C, D, generator=g) * 2 - 1,
        "action_mask": mask,
        "cond_states": torch.randn(n, cfg.n_encoder_states(), 5, generator=g),
        "state": torch.randn(n, 5, generator=g),
        "next_state": torch.randn(n, 5, generator=g),
        "has_next": torch.tensor([True, True, False, True, False, True]),
    }
    torch.manual_seed(3)
    loss, info = model(b, sample=sample)
    with torch.no_grad():
        u, m = b["action"].double(), mask.double()
        steps = (u[:, 1:] - u[:, :-1]).abs().mean(-1) * m[:, 1:] * m[:, :-1]
        v = (steps.sum(1) / ((C - 1) * cfg.scale_bound)).clamp(0, 1)  # Eq. 3
        mu, log_std = model.encode(b["action"], mask, b["cond_states"], v.float())
        mu, log_std = mu.double(), log_std.double()
        torch.manual_seed(3)
        eps = torch.randn(mu.shape) if sample else torch.zeros(mu.shape)
        z = mu + eps * log_std.exp()  # reparameterisation: sigma = exp(log sigma)
        u_hat, d_hat = model.decode_latent(b["state"], z.float(), v.float())
        a_std = model.action_std.double()
        e = ((u_hat.double() - u) / a_std) ** 2 * m[..., None]
        sig2 = (2 * log_std).exp()
        kl_each = 0.5 * (mu**2 + sig2 - 1 - torch.log(sig2)).sum(-1)
        s_n = (b["state"].double() - model.state_mean) / model.state_std
        s2_n = (b["next_state"].double() - model.state_mean) / model.state_std
        err = d_hat.double() - (s2_n - s_n)
        has = b["has_next"]
        recon = e.sum((1, 2)).mean()
        kl = kl_each.mean()
        dyn = err.pow(2).sum(-1).sqrt()[has].mean()
    want = dict(recon=recon.item(), kl=kl.item(), dyn=dyn.item())
    want["loss"] = want["recon"] + 0.5 * want["kl"] + 5.0 * want["dyn"]
    for key, val in want.items():
        assert info[key] == pytest.approx(val, rel=1e-4, abs=1e-6), key
    assert loss.item() == pytest.approx(want["loss"], rel=1e-4)
