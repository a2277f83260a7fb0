"""TD3BC.train against sfujim/TD3_BC's ``TD3_BC.train`` (tests/sfujim_reference.py), number
for number. Both sides start from the
same networks (deepcopies), see the same batches and draw the target noise from the same
torch RNG state, so every parameter of actor, critic and both targets must agree to ~1e-6.
"""

from __future__ import annotations

import copy

import pytest
import torch
from sfujim_reference import SfujimTD3BC

from grasp_mars.policies.td3bc.core import TD3BC, Actor, Critic

S, A, B, N = 5, 3, 32, 8  # state dim, action dim, batch, updates (4 actor updates)
ATOL = 1e-6


def _batches(n=N, seed=0):
    """Fixed batches: random states, actions in [-1, 1], rewards, and some terminal rows."""
    g = torch.Generator().manual_seed(seed)
    out = []
    for _ in range(n):
        nd = (torch.rand(B, 1, generator=g) > 0.25).float()
        out.append(
            (
                torch.randn(B, S, generator=g) * 3,  # wide: Q of both signs in a batch
                torch.rand(B, A, generator=g) * 2 - 1,
                torch.randn(B, S, generator=g) * 3,
                torch.randn(B, 1, generator=g),
                nd,
            )
        )
    return out


def _pair(lr=(1e-3, 3e-3), **hp):
    """Ours and the reference, from the same initial networks (seed 0)."""
    torch.manual_seed(0)
    actor, critic = Actor(S, A, [16, 16]), Critic(S, A, [16, 16])
    with torch.no_grad():  # near-saturated dims, so that clamping pi' + noise to [-1, 1] binds
        actor.net[-1].bias.copy_(torch.tensor([1.5, -1.5, 0.0]))
        critic.q1[-1].bias.zero_()  # Q of both signs: mean |Q| is not |mean Q|
    ours = TD3BC(copy.deepcopy(actor), copy.deepcopy(critic), lr[0], lr[1], **hp)
    ref = SfujimTD3BC(copy.deepcopy(actor), copy.deepcopy(critic), lr[0], lr[1], **hp)
    return ours, ref


def _max_diff(ours, ref) -> dict[str, float]:
    pairs = {
        "actor": (ours.actor, ref.actor),
        "critic": (ours.critic, ref.critic),
        "actor_target": (ours.actor_target, ref.actor_target),
        "critic_target": (ours.critic_target, ref.critic_target),
    }
    out = {}
    for name, (a, b) in pairs.items():
        pa, pb = list(a.parameters()), list(b.parameters())
        assert len(pa) == len(pb)
        out[name] = max((x - y).abs().max().item() for x, y in zip(pa, pb, strict=True))
    return out


def _run(ours, ref, batches, masks=None, stats=True):
    infos = []
    for i, batch in enumerate(batches):
        m = None if masks is None else masks[i]
        torch.manual_seed(100 + i)  # the same target-noise draw on both sides
        mine = ours.train(*batch, bc_mask=m, stats=stats)
        torch.manual_seed(100 + i)
        theirs = ref.train(*batch, bc_mask=m)
        infos.append((mine, theirs))
    return infos


HYPER = [
    {},  # sfujim's defaults
    # clip that binds often, a fast tau, another delay, alpha and discount
    dict(policy_noise=0.6, noise_clip=0.3, tau=0.2, policy_freq=3, alpha=1.0, discount=0.9),
]


@pytest.mark.parametrize("hp", HYPER, ids=["defaults", "binding_clip_fast_tau"])
def test_update_matches_sfujim_parameter_for_parameter(hp):
    """N updates on fixed batches leave actor, critic and both targets equal to sfujim's."""
    ours, ref = _pair(**hp)
    before = [p.clone() for p in ours.actor.parameters()]
    infos = _run(ours, ref, _batches())
    diffs = _max_diff(ours, ref)
    assert all(d < ATOL for d in diffs.values()), diffs
    # the comparison is not vacuous: the actor and its target moved
    now = ours.actor.parameters()
    moved = max((p - q).abs().max().item() for p, q in zip(now, before, strict=True))
    assert moved > 1e-3
    assert ours.total_it == ref.total_it == N
    freq = hp.get("policy_freq", 2)
    for k, (mine, theirs) in enumerate(infos, start=1):
        assert ("actor_loss" in mine) == (k % freq == 0) == ("actor_loss" in theirs)
        for key, val in theirs.items():
            assert mine[key] == pytest.approx(val, rel=1e-5, abs=1e-6), (k, key)


def test_masked_bc_matches_sfujim_with_the_documented_mask():
    """With a partial bc_mask, ours equals sfujim plus core.py's masked BC mean (documented)."""
    ours, ref = _pair()
    g = torch.Generator().manual_seed(7)
    masks = [(torch.rand(B, A, generator=g) > 0.4).float() for _ in range(N)]
    infos = _run(ours, ref, _batches(), masks)
    diffs = _max_diff(ours, ref)
    assert all(d < ATOL for d in diffs.values()), diffs
    for mine, theirs in infos:
        if "bc_loss" in theirs:
            assert mine["bc_loss"] == pytest.approx(theirs["bc_loss"], rel=1e-5)


def test_all_ones_mask_and_stats_off_are_sfujims_update():
    """bc_mask of ones and stats=False change nothing: still sfujim's plain update."""
    ours, ref = _pair()
    ones = [torch.ones(B, A) for _ in range(N)]
    _run(ours, ref, _batches(), ones, stats=False)
    diffs = _max_diff(ours, ref)
    assert all(d < ATOL for d in diffs.values()), diffs
    # and the reference itself was run with mask None (sfujim's F.mse_loss) in another pair
    ours2, ref2 = _pair()
    batches = _batches()
    for i, batch in enumerate(batches):
        torch.manual_seed(100 + i)
        ours2.train(*batch, bc_mask=torch.ones(B, A), stats=False)
        torch.manual_seed(100 + i)
        ref2.train(*batch)
    diffs = _max_diff(ours2, ref2)
    assert all(d < ATOL for d in diffs.values()), diffs
