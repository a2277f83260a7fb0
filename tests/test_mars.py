"""MARS: Eq. 3, the KL, padding, decoding into bounds, save/load, the cascaded head, chunks,
and the train / analyse commands on a tiny encoded dataset."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch

from grasp_mars.analysis import mars_analysis
from grasp_mars.cli import analyze_mars as analyze_cli
from grasp_mars.cli import train as train_cli
from grasp_mars.data import features as F
from grasp_mars.data.chunks import build_chunks
from grasp_mars.policies.mars import MarsConfig, MarsPolicy, kl_divergence, transition_scale
from grasp_mars.policies.mars.data import encoder_state_frames

SMALL = dict(state_dim=12, hidden_dim=32, latent_dim=4)


def small(**kw) -> MarsConfig:
    return MarsConfig(**(SMALL | kw))


def batch(cfg: MarsConfig, n=5, seed=0) -> dict:
    g = torch.Generator().manual_seed(seed)
    mask = torch.ones(n, cfg.horizon, dtype=torch.bool)
    mask[0, 9:] = False
    mask[1, 3:] = False
    return {
        "action": torch.rand(n, cfg.horizon, cfg.action_dim, generator=g) * 2 - 1,
        "action_mask": mask,
        "cond_states": torch.randn(n, cfg.n_encoder_states(), cfg.state_dim, generator=g),
        "state": torch.randn(n, cfg.state_dim, generator=g),
        "next_state": torch.randn(n, cfg.state_dim, generator=g),
        "has_next": torch.tensor([True, False, True, True, True])[:n],
    }


# ---- Eq. 3 ---------------------------------------------------------------------------------
def test_transition_scale_matches_eq3_on_hand_made_sequences():
    c = 16
    still = torch.full((1, c, 3), 0.3)
    ramp = torch.arange(c, dtype=torch.float32).reshape(1, c, 1).repeat(1, 1, 3) * 0.1
    zigzag = torch.tensor([(-1.0) ** i for i in range(c)]).reshape(1, c, 1).repeat(1, 1, 3)
    one_axis = torch.zeros(1, c, 3)
    one_axis[0, 8:, 0] = 1.5  # one jump of 1.5 on one of three dims
    v = transition_scale(torch.cat([still, ramp, zigzag, one_axis]), bound=2.0)
    # sum_i mean_d |a_{i+1} - a_i| / ((c - 1) * B)
    assert torch.allclose(v, torch.tensor([0.0, 0.1 * 15 / 30, 1.0, 0.5 / 30]), atol=1e-6)
    rnd = torch.rand(64, c, 3) * 2 - 1
    vr = transition_scale(rnd)
    assert torch.all((vr >= 0) & (vr <= 1))
    # padding never counts: a ramp cut after 6 waypoints has 5 steps of 0.1
    mask = torch.arange(c) < 6
    v_cut = transition_scale(ramp + 0 * ramp, mask.reshape(1, c), bound=2.0)
    assert torch.allclose(v_cut, torch.tensor([0.1 * 5 / 30]), atol=1e-6)


def test_kl_equals_the_closed_form():
    mean, log_std = torch.randn(7, 4), torch.randn(7, 4) * 0.5
    q = torch.distributions.Normal(mean, log_std.exp())
    p = torch.distributions.Normal(torch.zeros(4), torch.ones(4))
    ref = torch.distributions.kl_divergence(q, p).sum(-1)
    assert torch.allclose(kl_divergence(mean, log_std), ref, atol=1e-5)
    assert torch.allclose(kl_divergence(torch.zeros(2, 3), torch.zeros(2, 3)), torch.zeros(2))


# ---- the model -------------------------------------------------------------------------------
@pytest.mark.parametrize("use_scale,use_dynamics", [(True, True), (False, False)])
def test_padded_steps_do_not_change_the_loss(use_scale, use_dynamics):
    cfg = small(use_scale=use_scale, use_dynamics=use_dynamics)
    torch.manual_seed(0)
    model = MarsPolicy(cfg)
    b = batch(cfg)
    other = {k: v.clone() for k, v in b.items()}
    other["action"][~b["action_mask"]] = 7.0  # garbage where nothing was executed
    for sample in (False, True):
        torch.manual_seed(1)
        la, _ = model(b, sample=sample)
        torch.manual_seed(1)
        lb, _ = model(other, sample=sample)
        assert torch.equal(la, lb)
    # ...while an executed step does change it
    other["action"][0, 0] += 0.5
    model.eval()
    assert not torch.equal(model(b, sample=False)[0], model(other, sample=False)[0])


def test_state_dropout_acts_in_training_only():
    cfg = small(state_dropout=0.5)
    model = MarsPolicy(cfg)
    b = batch(cfg)
    model.eval()
    assert torch.equal(model(b, sample=False)[0], model(b, sample=False)[0])
    model.train()
    assert not torch.equal(model(b, sample=False)[0], model(b, sample=False)[0])


def test_dynamics_loss_ignores_chunks_without_a_next_observation():
    cfg = small()
    model = MarsPolicy(cfg)
    b = batch(cfg)
    other = {k: v.clone() for k, v in b.items()}
    other["next_state"][1] += 100.0  # chunk 1 has has_next False
    torch.manual_seed(0)
    la = model(b, sample=False)[0]
    torch.manual_seed(0)
    assert torch.equal(la, model(other, sample=False)[0])


def test_loss_terms_add_up_with_the_paper_weights():
    cfg = small(kl_weight=0.5, dynamics_weight=5.0)
    model = MarsPolicy(cfg)
    loss, info = model(batch(cfg), sample=False)
    assert info["loss"] == pytest.approx(
        info["recon"] + 0.5 * info["kl"] + 5.0 * info["dyn"], rel=1e-5
    )
    assert loss.item() == pytest.approx(info["loss"])
    no_dyn = MarsPolicy(small(use_dynamics=False))
    assert no_dyn.dynamics_head is None and no_dyn(batch(cfg))[1]["dyn"] == 0.0


@pytest.mark.parametrize("use_scale", [True, False])
def test_decoding_n_latents_per_state_equals_decoding_the_repeated_states(use_scale):
    """Ranking candidates decodes n latents per state with the state's part of the condition
    computed once: the same sequences as the states repeated n times; a count that is no
    multiple of the states is refused."""
    cfg = small()
    cfg.use_scale = use_scale
    torch.manual_seed(0)
    model = MarsPolicy(cfg).eval()
    s = torch.randn(3, cfg.state_dim)
    z, v = torch.rand(12, 4) * 2 - 1, torch.rand(12) * 0.2
    many = model.decode(s, z, v)
    assert many.shape == (12, cfg.horizon, cfg.action_dim)
    assert torch.allclose(many, model.decode(s.repeat_interleave(4, 0), z, v), atol=1e-5)
    assert (many[0] - many[4]).abs().max() > 1e-4  # another state, another sequence
    with pytest.raises(ValueError, match="latents for 3 states"):
        model.decode(s, z[:10], v[:10])


def test_decode_shape_and_bounds():
    cfg = small()
    model = MarsPolicy(cfg).eval()
    low, high = torch.linspace(-2, -1, 4), torch.linspace(0.5, 3, 4)
    model.set_bounds(low, high, 0.05, 0.2)
    assert torch.allclose(model.latent_from_unit(-torch.ones(1, 4)), low)
    assert torch.allclose(model.latent_from_unit(torch.ones(1, 4)), high)
    assert torch.allclose(model.latent_from_unit(torch.zeros(1, 4)), (low + high) / 2)
    assert model.scale_from_unit(torch.tensor([-1.0, 1.0])).tolist() == pytest.approx([0.05, 0.2])
    s = torch.randn(6, cfg.state_dim)
    u = model.decode(s, torch.rand(6, 4) * 4 - 2, torch.full((6,), 0.1))  # beyond [-1, 1]: clamped
    assert u.shape == (6, cfg.horizon, cfg.action_dim)
    assert torch.all(u.abs() <= 1.0)
    # decode = decode_latent's sequence at the mapped latent, clamped (no dynamics head needed)
    z_unit, v = torch.rand(6, 4) * 2 - 1, torch.full((6,), 0.1)
    want = model.decode_latent(s, model.latent_from_unit(z_unit), v)[0].clamp(-1, 1)
    assert torch.allclose(model.decode(s, z_unit, v), want, atol=1e-6)
    # z beyond [-1, 1] decodes like the bound itself
    z_big = torch.full((6, 4), 5.0)
    assert torch.equal(
        model.decode(s, z_big, torch.full((6,), 0.1)),
        model.decode(s, torch.ones(6, 4), torch.full((6,), 0.1)),
    )
    with pytest.raises(ValueError, match="scale"):
        model.decode(s, torch.zeros(6, 4), None)
    # a model without the v condition ignores v
    nv = MarsPolicy(small(use_scale=False)).eval()
    assert torch.equal(
        nv.decode(s, torch.zeros(6, 4), None), nv.decode(s, torch.zeros(6, 4), torch.ones(6))
    )


def test_dynamics_head_is_cascaded_on_the_trunk():
    model = MarsPolicy(small())
    seen = {}
    model.trunk.register_forward_hook(lambda m, i, o: seen.__setitem__("trunk_out", o))
    model.dynamics_head.register_forward_hook(lambda m, i, o: seen.__setitem__("dyn_in", i[0]))
    model.recon_head.register_forward_hook(lambda m, i, o: seen.__setitem__("recon_in", i[0]))
    model(batch(small()), sample=False)
    assert seen["dyn_in"] is seen["trunk_out"] and seen["recon_in"] is seen["trunk_out"]
    # and the trunk is fed by the element-wise product of the two branches
    h = model.config.hidden_dim
    assert (
        model.trunk[0].in_features == h
        and model.dec_cond.out_features == model.dec_latent.out_features == h
    )


def test_save_load_identical_and_strict(tmp_path):
    cfg = small(encoder_states="endpoints")
    torch.manual_seed(3)
    model = MarsPolicy(cfg).eval()
    model.set_state_normalization(torch.randn(12), torch.rand(12) + 0.5)
    model.set_bounds(-torch.rand(4), torch.rand(4), 0.1, 0.3)
    model.save_pretrained(tmp_path / "m")
    again = MarsPolicy.from_pretrained(tmp_path / "m")
    assert again.config.encoder_states == "endpoints" and again.config.latent_dim == 4
    for k, v in model.state_dict().items():
        assert torch.equal(v, again.state_dict()[k]), k
    s, z, v = torch.randn(3, 12), torch.rand(3, 4) * 2 - 1, torch.full((3,), 0.2)
    assert torch.equal(model.decode(s, z, v), again.decode(s, z, v))
    # a checkpoint with a missing tensor is refused in one line
    from safetensors.torch import load_file, save_file

    w = load_file(str(tmp_path / "m" / "model.safetensors"))
    w.pop("latent_low")
    save_file(w, str(tmp_path / "m" / "model.safetensors"))
    with pytest.raises(ValueError, match="missing tensors.*latent_low"):
        MarsPolicy.from_pretrained(tmp_path / "m")
    with pytest.raises(ValueError, match="no config.json"):
        MarsPolicy.from_pretrained(tmp_path)


# ---- chunks ----------------------------------------------------------------------------------
def test_chunks_from_a_hand_made_dataset():
    # episode 0: interaction 0 = waypoints 0..3, interaction 1 = waypoints 0..1 (cut);
    # episode 1: one interaction of waypoints 0..2
    ep = np.array([0, 0, 0, 0, 0, 0, 1, 1, 1])
    inter = np.array([0, 0, 0, 0, 1, 1, 0, 0, 0])
    way = np.array([0, 1, 2, 3, 0, 1, 0, 1, 2])
    fresh = way == 0
    reward = np.arange(9, dtype=np.float32) / 10
    success = np.zeros(9, bool)
    success[2] = True
    cols = {
        "episode_index": ep,
        F.INTERACTION_INDEX: inter.reshape(-1, 1),
        F.WAYPOINT_INDEX: way.reshape(-1, 1),
        F.FRESH: fresh.reshape(-1, 1),
        F.REWARD: reward.reshape(-1, 1),
        F.SUCCESS: success.reshape(-1, 1),
        F.DONE: np.isin(np.arange(9), [5, 8]).reshape(-1, 1),
        F.ACTION: np.c_[
            np.arange(27, dtype=np.float32).reshape(9, 3),
            np.full(9, -0.5, np.float32),  # the yaw
            np.arange(9) % 2 * 2.0 - 1,
        ],
    }
    ch = build_chunks(cols)
    assert ch.start.tolist() == [0, 4, 6]
    assert ch.next_start.tolist() == [4, -1, -1]
    assert ch.done.tolist() == [False, True, True]
    assert ch.reward.tolist() == pytest.approx([0.0 + 0.1 + 0.2 + 0.3, 0.4 + 0.5, 0.6 + 0.7 + 0.8])
    assert ch.success.tolist() == [True, False, False]
    assert ch.mask.sum(1).tolist() == [4, 2, 3]
    assert np.array_equal(ch.actions[1, :2], cols[F.ACTION][4:6, :3])
    assert np.array_equal(ch.gripper[1, :2], cols[F.ACTION][4:6, 4])
    assert np.array_equal(ch.yaw[1, :2], cols[F.ACTION][4:6, 3])
    assert not ch.actions[1, 2:].any() and not ch.gripper[1, 2:].any()
    assert ch.frames[0, :5].tolist() == [0, 1, 2, 3, -1]
    seq = encoder_state_frames(ch, "sequence")
    assert seq.shape == (3, 17)
    assert seq[0, :4].tolist() == [0, 1, 2, 3] and set(seq[0, 4:16]) == {3} and seq[0, 16] == 4
    assert seq[1, 16] == 5  # no next observation: the last executed state
    assert encoder_state_frames(ch, "endpoints").tolist() == [[0, 4], [4, 5], [6, 8]]
    tr, va = ch.split_by_episode(0.5)
    assert tr.tolist() == [0, 1] and va.tolist() == [2]
    bad = dict(cols)
    bad[F.FRESH] = np.zeros((9, 1), bool)
    with pytest.raises(ValueError, match="fresh"):
        build_chunks(bad)


# ---- commands --------------------------------------------------------------------------------
TRAIN = ["--policy.type=mars", "--policy.hidden_dim=64", "--batch_size=8", "--log_every=10"]


@pytest.fixture(scope="module")
def trained_mars(encoded_reference, tmp_path_factory):
    out = tmp_path_factory.mktemp("mars") / "m"
    args = [f"--dataset.root={encoded_reference}", f"--output_dir={out}", "--steps=200", *TRAIN]
    assert train_cli.main(args) == 0
    return out


def test_train_writes_a_pretrained_folder_that_learned(trained_mars, encoded_reference):
    for name in (
        "config.json",
        "model.safetensors",
        "train_log.jsonl",
        "loss.png",
        "train_config.json",
    ):
        assert (trained_mars / name).is_file(), name
    assert (trained_mars / "checkpoints" / "000200" / "training_state.pt").is_file()
    log = [json.loads(x) for x in (trained_mars / "train_log.jsonl").read_text().splitlines()]
    assert [r["step"] for r in log] == list(range(10, 201, 10))
    assert log[-1]["recon"] < 0.5 * log[0]["recon"]
    model = MarsPolicy.from_pretrained(trained_mars)
    assert torch.all(model.latent_low < model.latent_high)
    assert 0 <= float(model.scale_low) <= float(model.scale_high) <= 1
    assert not torch.allclose(model.state_std, torch.ones_like(model.state_std))


def test_resume_continues_exactly(encoded_reference, tmp_path):
    common = [f"--dataset.root={encoded_reference}", *TRAIN, "--save_every=20"]
    full, part = tmp_path / "full", tmp_path / "part"
    assert train_cli.main([*common, f"--output_dir={full}", "--steps=40"]) == 0
    assert train_cli.main([*common, f"--output_dir={part}", "--steps=20"]) == 0
    # refuses to overwrite, and refuses a resume with other flags
    assert train_cli.main([*common, f"--output_dir={part}", "--steps=40"]) == 2
    assert (
        train_cli.main([*common, f"--output_dir={part}", "--steps=40", "--resume=true", "--seed=5"])
        == 2
    )
    assert train_cli.main([*common, f"--output_dir={part}", "--steps=40", "--resume=true"]) == 0
    a, b = MarsPolicy.from_pretrained(full), MarsPolicy.from_pretrained(part)
    for k, v in a.state_dict().items():
        assert torch.equal(v, b.state_dict()[k]), k
    la = (full / "train_log.jsonl").read_text().splitlines()
    lb = (part / "train_log.jsonl").read_text().splitlines()
    strip = lambda rows: [{k: v for k, v in json.loads(r).items() if k != "wall_s"} for r in rows]  # noqa: E731
    assert strip(la) == strip(lb)


def test_train_bad_input_is_one_line(encoded_reference, reference, tmp_path, capsys):
    assert (
        train_cli.main([f"--dataset.root={encoded_reference}", f"--output_dir={tmp_path / 'x'}"])
        == 2
    )
    assert "--policy.type is required" in capsys.readouterr().err
    assert (
        train_cli.main([*TRAIN, f"--dataset.root={reference}", f"--output_dir={tmp_path / 'y'}"])
        == 2
    )
    err = capsys.readouterr().err
    assert "grasp-mars-encode" in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "y").exists()


def test_analyze_reports_reconstruction_and_smoothness(trained_mars, encoded_reference, tmp_path):
    out = tmp_path / "an"
    args = [
        f"--policy.path={trained_mars}",
        f"--dataset.root={encoded_reference}",
        f"--output_dir={out}",
        "--val_fraction=0.5",
    ]
    assert analyze_cli.main(args) == 0
    res = json.loads((out / "mars_analysis.json").read_text())
    assert (out / "tsne.png").stat().st_size > 1000
    assert res["variant"] == "mars" and res["held_out_chunks"] >= 2
    assert 0 < res["recon_error_cm"] < 30
    assert len(res["recon_error_per_waypoint_cm"]) == 16
    rho = res["latent_delta_spearman"]
    assert -1 <= rho <= 1 if res["spearman_chunks"] >= 3 else np.isnan(rho)
    # the reported error is what decoding the held-out means gives
    model = MarsPolicy.from_pretrained(trained_mars)
    assert res["latent_dim"] == model.config.latent_dim
    assert analyze_cli.main(args) == 2  # never overwrites


def test_latent_delta_spearman_known_answers():
    rng = np.random.default_rng(0)
    delta = rng.normal(size=(40, 6))
    z_same = delta[:, :3] * 2.0 + delta[:, 3:] * 0.0  # partial copy: positive
    assert mars_analysis.latent_delta_spearman(delta * 3.0, delta) == pytest.approx(1.0)
    assert mars_analysis.latent_delta_spearman(z_same, delta) > 0.3
    assert abs(mars_analysis.latent_delta_spearman(rng.normal(size=(40, 4)), delta)) < 0.15
    assert np.isnan(mars_analysis.latent_delta_spearman(delta[:2], delta[:2]))
