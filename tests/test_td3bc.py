"""TD3-BC: the update's pieces on known answers, transitions from hand-made datasets, the five
policy types trained on a tiny encoded dataset, save/load, seeding, and evaluation."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch
from conftest import train_tiny_mars

from grasp_mars.cli import eval as eval_cli
from grasp_mars.cli import train as train_cli
from grasp_mars.data import features as F
from grasp_mars.data.chunks import build_chunks
from grasp_mars.policies.factory import TD3BC_TYPES, PolicySpec, load_pretrained, make_policy
from grasp_mars.policies.td3bc import TD3BCPolicy
from grasp_mars.policies.td3bc.core import (
    TD3BC,
    Actor,
    Critic,
    bc_lambda,
    soft_update,
    target_noise,
)
from grasp_mars.policies.td3bc.heads import SequenceHead, SingleHead
from grasp_mars.training.td3bc import frame_transitions, interaction_transitions


# ---- the update ------------------------------------------------------------------------------
def test_lambda_known_answer():
    q = torch.tensor([[1.0], [-3.0], [2.0]])  # mean |Q| = 2
    assert bc_lambda(q, 2.5).item() == pytest.approx(1.25)
    q.requires_grad_(True)
    assert not bc_lambda(q, 2.5).requires_grad  # detached


def test_polyak_tau_one_copies_and_tau_zero_keeps():
    torch.manual_seed(0)
    a, b = Actor(4, 2, [8]), Actor(4, 2, [8])
    before = [p.clone() for p in a.parameters()]
    soft_update(a, b, 0.0)
    assert all(torch.equal(x, y) for x, y in zip(a.parameters(), before, strict=True))
    soft_update(a, b, 1.0)
    assert all(torch.equal(x, y) for x, y in zip(a.parameters(), b.parameters(), strict=True))
    c = Actor(4, 2, [8])
    mix = [p.clone() for p in c.parameters()]
    soft_update(c, b, 0.25)
    for p, m, s in zip(c.parameters(), mix, b.parameters(), strict=True):
        assert torch.allclose(p, 0.75 * m + 0.25 * s)


def test_target_noise_is_clipped():
    torch.manual_seed(0)
    n = target_noise(torch.zeros(20000, 3), policy_noise=0.2, noise_clip=0.5)
    assert n.abs().max().item() == pytest.approx(0.5)
    assert 0.17 < n.std().item() < 0.21
    big = target_noise(torch.zeros(1000, 3), policy_noise=10.0, noise_clip=0.5)
    assert big.abs().max().item() <= 0.5 and (big.abs() == 0.5).float().mean() > 0.9


def _random_batch(n=64, s=6, a=2, seed=0):
    g = torch.Generator().manual_seed(seed)
    return (
        torch.randn(n, s, generator=g),
        torch.rand(n, a, generator=g) * 2 - 1,
        torch.randn(n, s, generator=g),
        torch.randn(n, 1, generator=g),
        torch.ones(n, 1),
    )


def test_update_delays_the_actor_and_lowers_the_critic_loss():
    torch.manual_seed(0)
    algo = TD3BC(Actor(6, 2, [32, 32]), Critic(6, 2, [32, 32]), actor_lr=1e-3, critic_lr=1e-3)
    batch = _random_batch()
    first = algo.train(*batch)
    assert "actor_loss" not in first  # policy_freq 2: no actor update on the first step
    second = algo.train(*batch)
    assert {"actor_loss", "bc_loss", "lambda"} <= set(second)
    losses = [algo.train(*batch)["critic_loss"] for _ in range(300)]
    assert np.mean(losses[-20:]) < 0.5 * first["critic_loss"]


def test_done_cuts_the_bootstrap():
    algo = TD3BC(Actor(6, 2, [8]), Critic(6, 2, [8]), actor_lr=1e-3, critic_lr=1e-3)
    s, a, s2, r, _ = _random_batch()
    info = algo.train(s, a, s2, r, torch.zeros_like(r))
    assert info["target_q_mean"] == pytest.approx(r.mean().item(), abs=1e-6)


# ---- transitions ---------------------------------------------------------------------------
def _hand_made():
    # episode 0: interaction 0 = waypoints 0..2, interaction 1 = 0..1; episode 1: 0..2
    ep = np.array([0, 0, 0, 0, 0, 1, 1, 1])
    return {
        "episode_index": ep,
        F.INTERACTION_INDEX: np.array([0, 0, 0, 1, 1, 0, 0, 0]).reshape(-1, 1),
        F.WAYPOINT_INDEX: np.array([0, 1, 2, 0, 1, 0, 1, 2]).reshape(-1, 1),
        F.FRESH: np.array([1, 0, 0, 1, 0, 1, 0, 0], bool).reshape(-1, 1),
        F.REWARD: np.array([0.1, 0.2, 1.0, 0.0, 2.0, -0.5, 0.0, 0.5], np.float32).reshape(-1, 1),
        F.SUCCESS: np.zeros((8, 1), bool),
        F.DONE: np.array([0, 0, 0, 0, 1, 0, 0, 1], bool).reshape(-1, 1),
        F.ACTION: np.c_[
            np.arange(24, dtype=np.float32).reshape(8, 3) / 30,
            np.zeros(8, np.float32),  # the yaw
            np.ones(8, np.float32),
        ],
    }


def test_interaction_transitions_have_s_summed_r_next_s_and_done():
    cols = _hand_made()
    tr = interaction_transitions(build_chunks(cols), SingleHead())
    assert tr.state.tolist() == [0, 3, 5]
    assert tr.next_state.tolist() == [3, 3, 5]  # s' of a round's last interaction is unused
    assert tr.reward.tolist() == pytest.approx([1.3, 2.0, 0.0])
    assert tr.done.tolist() == [False, True, True]
    assert np.array_equal(tr.action, cols[F.ACTION][[0, 3, 5], :3])
    seq = interaction_transitions(build_chunks(cols), SequenceHead())
    assert seq.action.shape == (3, 48)
    a = seq.action.reshape(3, 16, 3)
    assert np.array_equal(a[1, :2], cols[F.ACTION][3:5, :3]) and np.all(a[1, 2:] == a[1, 1])
    assert seq.bc_mask[1].sum() == 6 and seq.bc_mask[0].sum() == 9


def test_frame_transitions_step_one_waypoint():
    cols = _hand_made()
    tr = frame_transitions(cols)
    assert tr.state.tolist() == list(range(8))
    assert tr.next_state.tolist() == [1, 2, 3, 4, 4, 6, 7, 7]
    assert tr.done.tolist() == [False, False, False, False, True, False, False, True]
    assert tr.reward.tolist() == pytest.approx(cols[F.REWARD].reshape(-1).tolist())


# ---- the five policies -----------------------------------------------------------------------
SMALL = ["--policy.hidden_dims=[32,32]", "--batch_size=16", "--log_every=25", "--save_every=0"]


@pytest.fixture(scope="module")
def tiny_mars(encoded_reference, tmp_path_factory):
    out = tmp_path_factory.mktemp("mars_for_td3bc") / "m"
    return train_tiny_mars(encoded_reference, out, "--policy.encoder_states=endpoints")


@pytest.fixture(scope="module")
def trained(encoded_reference, tiny_mars, tmp_path_factory):
    root = tmp_path_factory.mktemp("td3bc")
    out = {}
    for kind in TD3BC_TYPES:
        extra = [f"--policy.mars_path={tiny_mars}"] if kind == "mars_td3bc" else []
        args = [f"--policy.type={kind}", f"--dataset.root={encoded_reference}", *SMALL, *extra]
        assert train_cli.main([*args, f"--output_dir={root / kind}", "--steps=100"]) == 0, kind
        out[kind] = root / kind
    return out


def test_each_policy_saves_a_self_contained_folder(trained, tmp_path):
    for kind, path in trained.items():
        assert (path / "encoder" / "model.safetensors").is_file(), kind
        assert (path / "mars").is_dir() == (kind == "mars_td3bc"), kind
        log = [json.loads(x) for x in (path / "train_log.jsonl").read_text().splitlines()]
        assert {"critic_loss", "q_mean", "actor_loss", "val_bc"} <= set(log[-1]), kind
        policy = load_pretrained(path)
        assert isinstance(policy, TD3BCPolicy) and policy.config.type == kind
        # the folder still works when moved (paths inside are relative)
        moved = tmp_path / kind
        import shutil

        shutil.copytree(path, moved, ignore=shutil.ignore_patterns("checkpoints"))
        again = load_pretrained(moved)
        for k, v in policy.state_dict().items():
            assert torch.equal(v, again.state_dict()[k]), (kind, k)
        d = torch.rand(2, 64, 64) * 0.3 + 0.5
        a = policy.predict_action_chunk({F.DEPTH: d})
        assert a.shape == (2, 16, policy.head.dim) and torch.all(a.abs() <= 1)
        assert policy.head.dim == (5 if kind == "mars_td3bc" else 3)  # MARS's default: 5 wide
        assert torch.equal(a, again.predict_action_chunk({F.DEPTH: d}))
        if policy.head.name == "single":
            assert torch.all(a == a[:, :1])  # one target held over the sequence
        # the state path gives the same as the depth path
        s = policy.encoder(d)
        assert torch.allclose(policy.predict_action_chunk({F.ENV_STATE: s}), a)


def test_the_same_seed_gives_the_same_losses(encoded_reference, tmp_path):
    logs = []
    for name in ("a", "b"):
        args = ["--policy.type=multistep_td3bc", f"--dataset.root={encoded_reference}", *SMALL]
        assert train_cli.main([*args, f"--output_dir={tmp_path / name}", "--steps=50"]) == 0
        rows = (tmp_path / name / "train_log.jsonl").read_text().splitlines()
        logs.append([{k: v for k, v in json.loads(r).items() if k != "wall_s"} for r in rows])
    assert logs[0] == logs[1]


def test_mars_td3bc_needs_a_mars_folder(encoded_reference, tmp_path, capsys):
    args = ["--policy.type=mars_td3bc", f"--dataset.root={encoded_reference}"]
    assert train_cli.main([*args, f"--output_dir={tmp_path / 'x'}"]) == 2
    assert "mars_path" in capsys.readouterr().err
    assert not (tmp_path / "x").exists()


def test_eval_runs_a_trained_folder_and_refuses_others(trained, tiny_mars, tmp_path, capsys):
    out = tmp_path / "ev"
    flags = ["--rounds=1", "--interactions=2", "--scene.num_objects=2"]
    path = trained["mars_td3bc"]
    assert eval_cli.main([f"--policy.path={path}", f"--output_dir={out}", *flags]) == 0
    info = json.loads((out / "eval_info.json").read_text())
    assert info["per_round"][0]["interactions"] == 2
    dense = make_policy(PolicySpec(path=str(trained["dense_td3bc"])))
    assert dense.observe_every == 12
    out2 = tmp_path / "ev2"
    assert (
        eval_cli.main([f"--policy.path={trained['dense_td3bc']}", f"--output_dir={out2}", *flags])
        == 0
    )
    # 1.5 x 2 interactions x 16 = 48 waypoints observed every 12: 4 observations
    assert json.loads((out2 / "eval_info.json").read_text())["per_round"][0]["interactions"] == 4
    capsys.readouterr()
    assert (
        eval_cli.main([f"--policy.path={tiny_mars}", f"--output_dir={tmp_path / 'e3'}", *flags])
        == 2
    )
    assert "MARS action decoder" in capsys.readouterr().err
    assert (
        eval_cli.main([f"--policy.path={tmp_path}", f"--output_dir={tmp_path / 'e4'}", *flags]) == 2
    )
    assert "no config.json" in capsys.readouterr().err


def test_a_policy_folder_with_a_missing_tensor_is_one_line(trained, tmp_path, capsys):
    import shutil

    from safetensors.torch import load_file, save_file

    broken = tmp_path / "broken"
    shutil.copytree(trained["td3bc"], broken, ignore=shutil.ignore_patterns("checkpoints"))
    w = load_file(str(broken / "model.safetensors"))
    w.pop("actor.net.0.weight")
    save_file(w, str(broken / "model.safetensors"))
    flags = ["--rounds=1", "--interactions=1", "--scene.num_objects=1"]
    assert eval_cli.main([f"--policy.path={broken}", f"--output_dir={tmp_path / 'e'}", *flags]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "missing tensors" in err[0] and "actor.net.0.weight" in err[0]
    assert not (tmp_path / "e").exists()


def test_evaluation_during_training_is_logged(encoded_reference, tmp_path):
    out = tmp_path / "ev_train"
    args = ["--policy.type=td3bc", f"--dataset.root={encoded_reference}", *SMALL]
    flags = ["--steps=40", "--eval_every=20", "--eval_rounds=1", f"--output_dir={out}"]
    assert train_cli.main([*args, *flags]) == 0
    rows = [json.loads(x) for x in (out / "train_log.jsonl").read_text().splitlines()]
    evals = [r for r in rows if "eval_gsr" in r]
    assert [r["step"] for r in evals] == [20, 40]
    assert all(0 <= r["eval_gsr"] <= 1 and 0 < r["eval_msr"] <= 1 for r in evals)
    mars = ["--policy.type=mars", f"--dataset.root={encoded_reference}", "--eval_every=5"]
    assert train_cli.main([*mars, f"--output_dir={tmp_path / 'm'}"]) == 2


def test_a_mars_td3bc_folder_carries_mars_without_its_checkpoints(trained):
    mars_copy = trained["mars_td3bc"] / "mars"
    assert (mars_copy / "model.safetensors").is_file()
    assert not (mars_copy / "checkpoints").exists()


def test_candidates_execute_the_latent_the_critic_values_most(trained):
    policy = load_pretrained(trained["mars_td3bc"])
    d = torch.rand(3, 64, 64) * 0.3 + 0.5
    s = policy.encoder(d)
    s_n = policy.normalize_state(s)
    a = policy.actor(s_n)
    policy.reseed_candidates(7)
    best = policy.best_candidate(s_n, a, 16)
    # recompute the 17 candidates of each row with the same draws and check the choice
    gen = torch.Generator().manual_seed(7)
    z = torch.randn(3, 16, a.shape[1] - 1, generator=gen)
    mars = policy.mars
    half = (mars.latent_high - mars.latent_low) / 2
    z_unit = ((z - (mars.latent_high + mars.latent_low) / 2) / half).clamp(-1, 1)
    cand = torch.cat([a[:, None], torch.cat([z_unit, a[:, None, -1:].expand(3, 16, 1)], -1)], 1)
    for i in range(3):
        q1, q2 = policy.critic(s_n[i].expand(17, -1), cand[i])
        q = torch.minimum(q1, q2)[:, 0]
        assert torch.allclose(best[i], cand[i, int(q.argmax())])
        assert torch.minimum(*policy.critic(s_n[i : i + 1], best[i : i + 1])) >= q.max() - 1e-4
    # 0 candidates = the actor's own output; the chunk follows the choice
    assert torch.equal(
        policy.predict_action_chunk({F.ENV_STATE: s}), policy.actions_to_sequence(s, a).clamp(-1, 1)
    )
    policy.config.candidates = 16
    policy.reseed_candidates(7)
    chunk = policy.predict_action_chunk({F.ENV_STATE: s})
    assert torch.allclose(chunk, policy.actions_to_sequence(s, best).clamp(-1, 1))


def test_sequence_proposals_move_the_actors_sequence_as_a_whole():
    """multistep_td3bc's candidates: the actor's 16 x 5 sequence shifted in x, y, z and turned,
    the same shift at every waypoint, the gripper commands untouched, yaws wrapped into
    [-1, 1); refinement draws around the elites across the yaw's wrap; a seed repeats."""
    head = SequenceHead(16, dim=5)
    g = torch.Generator().manual_seed(0)
    seq = torch.zeros(2, 16, 5)
    seq[..., 0] = torch.linspace(-0.5, 0.5, 16)
    seq[..., 3] = 0.9
    seq[:, 8:, 4] = 1.0  # closes after waypoint 7
    cand = head.prior_candidates(seq.reshape(2, -1), 64, g).reshape(2, 64, 16, 5)
    shift = cand - seq[:, None]
    inner = (cand[..., :3].abs() < 0.999).all(-1).all(-1)  # no waypoint clipped
    assert inner.float().mean() > 0.5
    d = shift[inner][..., :3]
    assert torch.allclose(d, d[:, :1].expand_as(d), atol=1e-5)  # one shift per proposal
    assert 0.2 < d[:, 0, :2].std() < 0.4 and d[:, 0, 2].std() < 0.1
    assert torch.equal(cand[..., 4], seq[:, None, :, 4].expand(2, 64, 16))  # gripper kept
    assert (cand[..., 3] >= -1).all() and (cand[..., 3] < 1).all()
    turned = torch.remainder(cand[..., 3] - 0.9 + 1, 2) - 1  # the turn, across the wrap
    assert torch.allclose(turned, turned[..., :1].expand_as(turned), atol=1e-5)
    assert turned[..., 0].std() > 0.4  # uniform over the half turn
    again = head.prior_candidates(seq.reshape(2, -1), 64, torch.Generator().manual_seed(0))
    assert torch.equal(again.reshape(2, 64, 16, 5), cand)
    elites = seq[:, None].repeat(1, 4, 1, 1)
    elites[:, 1, :, 3] = -0.95  # across the wrap from 0.9: 0.15 away, not 1.85
    new = head.around(elites.reshape(2, 4, -1), 32, g).reshape(2, 32, 16, 5)
    gap = torch.remainder(new[..., 3] - 0.9 + 1, 2) - 1
    assert gap.abs().max() < 0.5
    # the value maps' proposals (sequences) are multistep actions as they are
    plans = torch.rand(2, 3, 16, 5)
    assert torch.equal(head.from_sequences(torch.zeros(2, 8), plans), plans.reshape(2, 3, 80))
    with pytest.raises(ValueError, match="map_proposals needs a sequence or latent head"):
        SingleHead(16, dim=5).from_sequences(torch.zeros(2, 8), plans)


def test_multistep_td3bc_ranks_its_proposals_as_mars_td3bc_does(trained):
    """candidates K > 0 on a multistep folder: the executed sequence is the best-valued of the
    actor's and K proposals, never worse than the actor's."""
    policy = load_pretrained(trained["multistep_td3bc"])
    s = policy.encoder(torch.rand(3, 64, 64) * 0.3 + 0.5)
    s_n = policy.normalize_state(s)
    a = policy.actor(s_n)
    policy.config.candidates, policy.config.refine_iters = 16, 1
    policy.reseed_candidates(2)
    best = policy.best_candidate(s_n, a, 16)
    q = lambda x: torch.minimum(*policy.critic(s_n, x))[:, 0]  # noqa: E731
    assert torch.all(q(best) >= q(a) - 1e-6) and (best - a).abs().max() > 1e-3
    policy.reseed_candidates(2)
    chunk = policy.predict_action_chunk({F.ENV_STATE: s})
    assert torch.allclose(chunk, policy.actions_to_sequence(s, best).clamp(-1, 1))


def test_refinement_draws_around_the_elites_and_never_does_worse(trained):
    """refine_iters: each round adds K draws from a Gaussian fitted to the best elites (z only,
    the best elite's v); the executed latent is the best of all, so its value is at least the
    unrefined choice's, and the same seed gives the same choice."""
    policy = load_pretrained(trained["mars_td3bc"])
    d = torch.rand(4, 64, 64) * 0.3 + 0.5
    s_n = policy.normalize_state(policy.encoder(d))
    a = policy.actor(s_n)
    policy.reseed_candidates(3)
    cand, q = policy.candidates(s_n, a, 8)
    more, q_more = policy.refine(s_n, cand, q, 8, 2, 3)
    assert more.shape == (4, 9 + 16, a.shape[1]) and torch.equal(more[:, :9], cand)
    assert torch.equal(q_more[:, :9], q)
    elite = cand[torch.arange(4)[:, None], q.topk(3, dim=1).indices]
    first = more[:, 9:17]
    assert torch.all(first[..., -1] == elite[:, :1, -1])  # v of the best elite
    lo = elite[..., :-1].min(1, keepdim=True).values - 4 * elite[..., :-1].std(1, keepdim=True)
    hi = elite[..., :-1].max(1, keepdim=True).values + 4 * elite[..., :-1].std(1, keepdim=True)
    inside = ((first[..., :-1] >= lo - 0.1) & (first[..., :-1] <= hi + 0.1)).float().mean()
    assert inside > 0.95  # drawn around the elites, not from the prior
    policy.config.refine_iters = 0
    policy.reseed_candidates(3)
    plain = policy.best_candidate(s_n, a, 8)
    policy.config.refine_iters = 2
    policy.config.refine_elites = 3
    policy.reseed_candidates(3)
    refined = policy.best_candidate(s_n, a, 8)
    policy.reseed_candidates(3)
    assert torch.equal(refined, policy.best_candidate(s_n, a, 8))
    q_plain = torch.minimum(*policy.critic(s_n, plain))
    q_ref = torch.minimum(*policy.critic(s_n, refined))
    assert torch.all(q_ref >= q_plain - 1e-6) and torch.allclose(q_ref[:, 0], q_more.max(1).values)


def test_eval_candidates_flag_applies_to_mars_td3bc_only(trained, tmp_path, capsys):
    flags = ["--rounds=1", "--interactions=1", "--scene.num_objects=1"]
    out = tmp_path / "c"
    path = trained["mars_td3bc"]
    assert (
        eval_cli.main(
            [f"--policy.path={path}", "--policy.candidates=8", f"--output_dir={out}", *flags]
        )
        == 0
    )
    assert json.loads((out / "eval_info.json").read_text())["config"]["policy"]["candidates"] == 8
    capsys.readouterr()
    bad = tmp_path / "bad"
    assert (
        eval_cli.main(
            [
                f"--policy.path={trained['td3bc']}",
                "--policy.candidates=8",
                f"--output_dir={bad}",
                *flags,
            ]
        )
        == 2
    )
    assert "mars_td3bc" in capsys.readouterr().err and not bad.exists()
    assert (
        eval_cli.main(
            ["--policy.type=oracle", "--policy.candidates=8", f"--output_dir={bad}", *flags]
        )
        == 2
    )
    assert not bad.exists()


def test_policy_diagnostics_on_held_out_interactions(trained, encoded_reference):
    from grasp_mars.analysis.diagnostics import policy_diagnostics
    from grasp_mars.data.chunks import load_chunks

    chunks, _ = load_chunks(encoded_reference)
    _, val = chunks.split_by_episode(0.1)
    for kind in ("mars_td3bc", "multistep_td3bc"):
        d = policy_diagnostics(trained[kind], encoded_reference)
        assert d["held_out_interactions"] == len(val), kind
        assert 0.0 <= d["actor_saturated"] <= 1.0 and d["grasp_point_error_cm"] >= 0.0
        assert np.isnan(d["critic_auc"]) or 0.0 <= d["critic_auc"] <= 1.0
        assert d["held_out_success_rate"] == pytest.approx(chunks.success[val].mean())
        assert ("bc_target_clipped" in d) == (kind == "mars_td3bc")
        assert ("decoder_state_sensitivity_cm" in d) == (kind == "mars_td3bc")
        near = d["nearest_object_xy_cm"]
        assert all(v >= 0 for v in near.values()) and ("prior_samples" in near) == (
            kind == "mars_td3bc"
        )
        assert 0.0 <= d["critic_advantage_auc"] <= 1.0 or np.isnan(d["critic_advantage_auc"])
        g = d["gates"]
        assert g["critic_auc"] == d["critic_auc"] or np.isnan(g["critic_auc"])
        assert 0.0 <= g["policy_within_1_5cm"] <= 1.0 and "candidates_within_1_5cm" not in g
        assert 0 <= g["near_object_interactions"] <= len(val)
    c = policy_diagnostics(trained["mars_td3bc"], encoded_reference, candidates=8)["gates"]
    assert 0.0 <= c["candidates_within_1_5cm"] <= 1.0
    assert np.isnan(c["candidate_ranking_auc"]) or 0.0 <= c["candidate_ranking_auc"] <= 1.0
    # multistep TD3-BC ranks the same budget of its own proposals (equal selection)
    m = policy_diagnostics(trained["multistep_td3bc"], encoded_reference, candidates=8)["gates"]
    assert 0.0 <= m["candidates_within_1_5cm"] <= 1.0
    with pytest.raises(ValueError, match="interaction-level"):
        policy_diagnostics(trained["td3bc"], encoded_reference)


class _ConstantActor(torch.nn.Module):
    """An actor that outputs ``value`` whatever the state."""

    def __init__(self, value):
        super().__init__()
        self.value = torch.as_tensor(value, dtype=torch.float32)

    def forward(self, state):
        return self.value.expand(len(state), -1).clone()


def test_single_step_diagnostics_measure_the_actors_gripper_and_target(
    encoded_reference, tmp_path, monkeypatch
):
    """On the held-out frames: an actor that always closes closes at every recorded grasp and
    everywhere else; one that never closes, nowhere; the target error is the distance from its
    constant target to the recorded ones. Sequence policies and a policy without the gripper
    command are refused."""
    from grasp_mars.analysis import diagnostics
    from grasp_mars.control.action_space import normalised_to_world
    from grasp_mars.data.chunks import split_by_episode
    from grasp_mars.data.loading import read_columns
    from grasp_mars.policies import factory
    from grasp_mars.policies.td3bc.modeling_td3bc import OPEN_WIDTH_M

    out = tmp_path / "td3bc_gripper"
    flags = ["--policy.gripper=true", "--policy.robot_state=true", "--steps=10", *SMALL]
    args = ["--policy.type=td3bc", f"--dataset.root={encoded_reference}", f"--output_dir={out}"]
    assert train_cli.main([*args, *flags]) == 0
    cols = read_columns(encoded_reference, [F.STATE, F.ACTION, "episode_index"])
    _, val = split_by_episode(cols["episode_index"].reshape(-1), 0.1)
    opened = cols[F.STATE][val, -1] >= OPEN_WIDTH_M
    moment = opened & (cols[F.ACTION][val, -1] > 0)
    assert moment.sum() > 0 and (opened & ~moment).sum() > 0  # the data have both kinds

    real = factory.load_pretrained(out)
    target = np.array([0.1, -0.2, 0.3], dtype=np.float32)
    for grip, want in ((1.0, 1.0), (-1.0, 0.0)):
        policy = factory.load_pretrained(out)
        policy.actor = _ConstantActor(np.r_[target, 0.0, grip])
        monkeypatch.setattr(factory, "load_pretrained", lambda _p, pol=policy: pol)
        d = diagnostics.single_step_diagnostics(out, encoded_reference)
        assert d["held_out_decisions"] == len(val) and d["grasp_moments"] == moment.sum()
        assert d["recorded_close_share"] == pytest.approx(moment.sum() / opened.sum())
        assert d["close_at_grasp"] == want and d["false_close"] == want
        err = np.linalg.norm(
            normalised_to_world(cols[F.ACTION][val, :3]) - normalised_to_world(target), axis=1
        )
        assert d["target_error_cm"] == pytest.approx(np.median(err) * 100, rel=1e-5)
        step = np.linalg.norm(
            normalised_to_world(cols[F.ACTION][val, :3]) - cols[F.STATE][val, :3], axis=1
        )
        assert d["target_step_cm"] == pytest.approx(np.median(step) * 100, rel=1e-5)
    monkeypatch.setattr(factory, "load_pretrained", lambda _p: real)
    trained_actor = diagnostics.single_step_diagnostics(out, encoded_reference)
    assert 0.0 <= trained_actor["close_at_grasp"] <= 1.0
    monkeypatch.undo()
    with pytest.raises(ValueError, match="gripper command"):
        diagnostics.single_step_diagnostics(
            _no_gripper(encoded_reference, tmp_path), encoded_reference
        )
    multistep = tmp_path / "multistep"
    ms = ["--policy.type=multistep_td3bc", f"--dataset.root={encoded_reference}"]
    assert train_cli.main([*ms, f"--output_dir={multistep}", "--steps=5", *SMALL]) == 0
    with pytest.raises(ValueError, match="single-step"):
        diagnostics.single_step_diagnostics(multistep, encoded_reference)


def _no_gripper(encoded, tmp_path):
    out = tmp_path / "td3bc_no_gripper"
    args = ["--policy.type=td3bc", f"--dataset.root={encoded}", f"--output_dir={out}"]
    assert train_cli.main([*args, "--steps=5", *SMALL]) == 0
    return out


def test_grasp_uv_projects_the_grasp_waypoint_into_the_depth_image(trained):
    import copy

    from grasp_mars.control.action_space import world_to_normalised
    from grasp_mars.geometry import (
        CameraConfig,
        camera_intrinsics,
        camera_pose,
        depth_to_points_world,
    )
    from grasp_mars.policies.td3bc.configuration_td3bc import MultistepTD3BCConfig
    from grasp_mars.policies.td3bc.modeling_td3bc import GraspUV

    cfg = MultistepTD3BCConfig(grasp_features=True, hidden_dims=[32, 32])
    policy = TD3BCPolicy(cfg, encoder_path=str(trained["multistep_td3bc"] / "encoder"))
    cam = CameraConfig()
    pts = depth_to_points_world(
        np.full((64, 64), 0.55, dtype=np.float32), camera_intrinsics(cam), camera_pose(cam)
    )
    for r, c in [(40, 5), (30, 30), (50, 40)]:
        seq = np.zeros((16, 3))
        seq[7] = world_to_normalised(pts[r, c])
        assert np.all(np.abs(seq[7]) < 1)  # inside the action volume: no clamping
        a = torch.as_tensor(seq.reshape(1, -1), dtype=torch.float32)
        uv = GraspUV(policy)(torch.zeros(1, 512), a)[0].numpy()
        assert np.allclose(uv, [(c + 0.5) / 32 - 1, (r + 0.5) / 32 - 1], atol=1e-4)
    # the target copy shares the projector; nothing of MARS or the encoder enters the weights
    target = copy.deepcopy(policy.critic)
    assert target._grasp["uv"] is policy.critic._grasp["uv"]
    assert all(
        k.split(".")[0] in ("actor", "critic", "state_mean", "state_std")
        for k in policy.state_dict()
    )
    # the sampled window follows the feature map: a bump under the grasp point raises the input
    s = torch.zeros(1, 512)
    uv = GraspUV(policy)(s, a)[0]
    col, row = int((uv[0] + 1) / 2 * 16), int((uv[1] + 1) / 2 * 16)
    s.view(1, 2, 16, 16)[0, :, row, col] = 1.0
    assert (
        policy.critic.local(s, a).abs().sum() > 0
        and policy.critic.local(torch.zeros(1, 512), a).abs().sum() == 0
    )


def test_grasp_features_train_save_and_reload(encoded_reference, tiny_mars, tmp_path):
    out = tmp_path / "gf"
    args = [
        "--policy.type=mars_td3bc",
        f"--policy.mars_path={tiny_mars}",
        "--policy.grasp_features=true",
    ]
    assert (
        train_cli.main(
            [
                *args,
                f"--dataset.root={encoded_reference}",
                *SMALL,
                f"--output_dir={out}",
                "--steps=30",
            ]
        )
        == 0
    )
    policy = load_pretrained(out)
    assert policy.config.grasp_features and type(policy.critic).__name__ == "GraspFeatureCritic"
    d = torch.rand(2, 64, 64) * 0.3 + 0.5
    assert torch.equal(
        policy.predict_action_chunk({F.DEPTH: d}),
        load_pretrained(out).predict_action_chunk({F.DEPTH: d}),
    )
    bad = tmp_path / "bad"
    assert (
        train_cli.main(
            [
                "--policy.type=td3bc",
                "--policy.grasp_features=true",
                f"--dataset.root={encoded_reference}",
                f"--output_dir={bad}",
            ]
        )
        == 2
    )
    assert not bad.exists()


def test_refine_iters_override_applies_to_sequence_policies_only(trained):
    """The acting overrides reach a mars_td3bc or multistep_td3bc folder's config and are
    validated there; a single-step policy has no candidates."""
    p = make_policy(PolicySpec(path=str(trained["mars_td3bc"]), candidates=4, refine_iters=2))
    assert p.model.config.candidates == 4 and p.model.config.refine_iters == 2
    p = make_policy(PolicySpec(path=str(trained["multistep_td3bc"]), refine_iters=2))
    assert p.model.config.refine_iters == 2
    with pytest.raises(ValueError, match="refine_iters applies to mars_td3bc and multistep"):
        make_policy(PolicySpec(path=str(trained["td3bc"]), refine_iters=2))
    with pytest.raises(ValueError, match="refine_iters must be >= 0"):
        make_policy(PolicySpec(path=str(trained["mars_td3bc"]), refine_iters=-1))
    with pytest.raises(ValueError, match="needs --policy.path"):
        make_policy(PolicySpec(type="oracle", candidates=4))
