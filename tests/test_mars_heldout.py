"""grasp-mars-analyze-mars's held-out reconstruction error, recomputed here from scratch: the
held-out chunks' encoder means decoded at s_t, clamped to [-1, 1], compared in world units
with the recorded waypoints over executed steps only."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch

from grasp_mars.cli import analyze_mars as analyze_cli
from grasp_mars.cli import train as train_cli
from grasp_mars.control.action_space import normalised_to_world
from grasp_mars.data import features as F
from grasp_mars.data.chunks import load_chunks
from grasp_mars.policies.mars import MarsConfig, MarsPolicy

VAL = 0.5


def _analyze(model, root, out) -> dict:
    args = [
        f"--policy.path={model}",
        f"--dataset.root={root}",
        f"--output_dir={out}",
        f"--val_fraction={VAL}",
    ]
    assert analyze_cli.main(args) == 0
    return json.loads((out / "mars_analysis.json").read_text())


KINDS = ["trained", "random"]


@pytest.fixture(scope="module")
def reports(encoded_reference, tmp_path_factory) -> dict:
    """kind -> (MARS folder, its analysis JSON); ``trained``: 30 steps, sequence-conditioned
    encoder, per-dim standardised actions; ``random``: untrained, endpoints encoder, raw action
    units, so the decoded sequence visibly depends on z and the clamp to [-1, 1] binds."""
    return {k: _make(k, encoded_reference, tmp_path_factory.mktemp(f"heldout_{k}")) for k in KINDS}


def _make(kind, encoded_reference, root):
    model = root / "mars"
    if kind == "trained":
        args = [
            "--policy.type=mars",
            "--policy.hidden_dim=32",
            "--policy.action_dim=3",  # the hand path this known answer decodes
            f"--dataset.root={encoded_reference}",
            f"--output_dir={model}",
            "--steps=30",
            "--batch_size=8",
            "--log_every=10",
        ]
        assert train_cli.main(args) == 0
    else:
        _, cols = load_chunks(encoded_reference, (F.ENV_STATE,))
        states = cols[F.ENV_STATE].astype(np.float32)
        cfg = MarsConfig(
            state_dim=states.shape[1],
            hidden_dim=32,
            action_dim=3,
            encoder_states="endpoints",
            standardize_actions="none",
        )
        torch.manual_seed(0)
        policy = MarsPolicy(cfg)
        policy.set_state_normalization(states.mean(0), states.std(0))
        with torch.no_grad():
            policy.dec_latent.weight.mul_(10.0)  # lean on z (default init barely reads it)
            policy.recon_head.bias.add_(0.95)  # part of the decoded waypoints lie past 1
        policy.save_pretrained(model)
    return model, _analyze(model, encoded_reference, root / "an")


def _held_out(root):
    """Held-out chunks (last VAL of episodes) and the states, read here from the dataset."""
    chunks, cols = load_chunks(root, (F.ENV_STATE,))
    states = cols[F.ENV_STATE].astype(np.float32)
    eps = np.unique(chunks.episode)
    n_val = max(1, int(round(VAL * len(eps))))
    held = np.flatnonzero(np.isin(chunks.episode, eps[len(eps) - n_val :]))
    return chunks, states, held


def _cond_states(chunks, states, i, mode):
    """The encoder's states of chunk i, written out: s before each waypoint (padding repeats
    the last executed one) and the next observation (else the last executed state)."""
    seq, last = [], int(chunks.start[i])
    for k in range(chunks.frames.shape[1]):
        if chunks.frames[i, k] >= 0:
            last = int(chunks.frames[i, k])
        seq.append(last)
    nxt = int(chunks.next_start[i]) if chunks.next_start[i] >= 0 else last
    frames = {"sequence": [*seq, nxt], "endpoints": [int(chunks.start[i]), nxt]}.get(
        mode, [int(chunks.start[i])]
    )
    return states[frames]


def _scale(u, mask, bound):
    """Eq. 3 by hand: sum over executed pairs of the mean |a_{k+1} - a_k|, / ((c - 1) B)."""
    c = len(u)
    tot = sum(np.abs(u[k + 1] - u[k]).mean() for k in range(c - 1) if mask[k] and mask[k + 1])
    return min(1.0, tot / ((c - 1) * bound))


def _decode_errors(model, chunks, states, held, latent="mean", clamp=True):
    """Per-waypoint world errors (m) of decoding held-out chunks, and delta / delta_hat."""
    cfg = model.config
    u = torch.as_tensor(chunks.actions[held])
    mask = torch.as_tensor(chunks.mask[held])
    v = torch.tensor([_scale(chunks.actions[i], chunks.mask[i], cfg.scale_bound) for i in held])
    v = v.float() if cfg.use_scale else None
    cond = torch.as_tensor(
        np.stack([_cond_states(chunks, states, i, cfg.encoder_states) for i in held])
    )
    s_t = torch.as_tensor(states[chunks.start[held]])
    nxt = np.where(chunks.next_start[held] >= 0, chunks.next_start[held], chunks.start[held])
    with torch.no_grad():
        mean, log_std = model.encode(u, mask, cond, v)
        g = torch.Generator().manual_seed(0)
        eps = torch.randn(mean.shape, generator=g)
        z = mean if latent == "mean" else mean + eps * log_std.exp()
        u_hat, d_hat = model.decode_latent(s_t, z, v)
        u_hat = (u_hat.clamp(-1.0, 1.0) if clamp else u_hat).numpy()
        delta = model.normalize_state(torch.as_tensor(states[nxt])) - model.normalize_state(s_t)
    err = np.linalg.norm(normalised_to_world(u_hat) - normalised_to_world(u.numpy()), axis=-1)
    return err, mask.numpy(), delta.numpy(), None if d_hat is None else d_hat.numpy()


@pytest.mark.parametrize("kind", KINDS)
def test_reported_error_is_decoding_the_held_out_means(reports, kind, encoded_reference):
    """recon_error_cm (mean, median, p90, per waypoint) equals decoding the encoder means."""
    path, res = reports[kind]
    model = MarsPolicy.from_pretrained(path).eval()
    chunks, states, held = _held_out(encoded_reference)
    err, mask, _, _ = _decode_errors(model, chunks, states, held)
    errs = err[mask]
    assert res["held_out_chunks"] == len(held) and res["held_out_waypoints"] == int(mask.sum())
    assert res["recon_error_cm"] == pytest.approx(errs.mean() * 100, rel=1e-5)
    assert res["recon_error_median_cm"] == pytest.approx(np.median(errs) * 100, rel=1e-5)
    assert res["recon_error_p90_cm"] == pytest.approx(np.percentile(errs, 90) * 100, rel=1e-5)
    per = res["recon_error_per_waypoint_cm"]
    assert len(per) == mask.shape[1]
    for k in range(mask.shape[1]):
        if mask[:, k].any():
            assert per[k] == pytest.approx(err[mask[:, k], k].mean() * 100, rel=1e-5), k


def test_the_check_tells_means_from_other_latents(reports, encoded_reference):
    """The check is discriminative (random model): a posterior sample instead of the means, or
    no clamp to [-1, 1], misses the reported error by far more than the tolerance above."""
    path, res = reports["random"]
    model = MarsPolicy.from_pretrained(path).eval()
    chunks, states, held = _held_out(encoded_reference)
    tol = 1e-5 * res["recon_error_cm"]  # the rel=1e-5 of the test above
    err_s, mask, _, _ = _decode_errors(model, chunks, states, held, latent="sample")
    assert abs(err_s[mask].mean() * 100 - res["recon_error_cm"]) > 20 * tol
    err_raw, mask, _, _ = _decode_errors(model, chunks, states, held, clamp=False)
    assert abs(err_raw[mask].mean() * 100 - res["recon_error_cm"]) > 20 * tol


@pytest.mark.parametrize("kind", KINDS)
def test_reported_dynamics_error_is_the_held_out_loss_term(reports, kind, encoded_reference):
    """dynamics_error is the training loss's dyn term (Eq. 7): the mean L2 norm of
    delta_hat - delta over the held-out chunks with a next state."""
    path, res = reports[kind]
    model = MarsPolicy.from_pretrained(path).eval()
    chunks, states, held = _held_out(encoded_reference)
    _, _, delta, d_hat = _decode_errors(model, chunks, states, held)
    has = chunks.next_start[held] >= 0
    want = float(np.linalg.norm(d_hat - delta, axis=-1)[has].mean())
    assert res["dynamics_error"] == pytest.approx(want, rel=1e-5)
    assert want != pytest.approx(float(((d_hat - delta) ** 2).mean(-1)[has].mean()), rel=1e-3)
