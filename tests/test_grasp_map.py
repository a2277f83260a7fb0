"""The grasp-map critic: it reads the heightmap where the action grasps, the same reading
anywhere on the table, and a mars_td3bc policy with it trains, saves, reloads and acts."""

from __future__ import annotations

import copy

import pytest
import torch

from grasp_mars.cli import train as train_cli
from grasp_mars.constants import WORKSPACE_ORIGIN_WORLD_M, WORKSPACE_SIZE_M
from grasp_mars.data import features as F
from grasp_mars.perception.heightmap import Heightmap
from grasp_mars.policies.factory import load_pretrained
from grasp_mars.policies.td3bc.grasp_map import HEIGHT_SCALE_M, GraspMapCritic, MapTrunk

CELLS, CROP, S = 16, 5, 4
CELL_M = WORKSPACE_SIZE_M / CELLS
OX, OY = WORKSPACE_ORIGIN_WORLD_M[:2]


def _critic() -> GraspMapCritic:
    """A critic whose action *is* the grasp point in world metres (no decoder)."""
    torch.manual_seed(0)
    hm = Heightmap(cells=CELLS)
    return GraspMapCritic(
        S, 3, [16], CELLS, CROP, lambda s, a: (a, None), lambda xy: hm.grid_coords(xy)
    ).eval()


def _state(bumps: list[tuple[int, int, float]]) -> torch.Tensor:
    hmap = torch.zeros(1, 2, CELLS, CELLS)
    hmap[:, 1] = 1.0
    for i, j, h in bumps:
        hmap[0, 0, i, j] = h
    return torch.cat([torch.zeros(1, S), hmap.flatten(1)], 1)


def _at(i: int, j: int, z: float) -> torch.Tensor:
    return torch.tensor([[OX + (i + 0.5) * CELL_M, OY + (j + 0.5) * CELL_M, z]])


def test_the_crop_is_centred_on_the_grasp_point_relative_to_its_height():
    critic = _critic()
    x, gz, _ = critic.local_input(_state([(6, 9, 0.04)]), _at(6, 9, 0.01))
    assert x.shape == (1, 3, CROP, CROP) and gz.item() == pytest.approx(0.01 / HEIGHT_SCALE_M)
    c = CROP // 2
    assert x[0, 1, c, c].item() == pytest.approx(0.04 / HEIGHT_SCALE_M, abs=1e-5)  # height
    assert x[0, 0, c, c].item() == pytest.approx(0.03 / HEIGHT_SCALE_M, abs=1e-5)  # relative
    assert x[0, 0, 0, 0].item() == pytest.approx(-0.01 / HEIGHT_SCALE_M, abs=1e-5)  # the table
    x2, *_ = critic.local_input(_state([(6, 9, 0.04)]), _at(7, 9, 0.01))  # one row further
    assert x2[0, 1, c - 1, c].item() == pytest.approx(0.04 / HEIGHT_SCALE_M, abs=1e-5)


def test_the_local_value_is_the_same_anywhere_on_the_table():
    """Translation-equivariant: the same bump under the same grasp, 5 cells apart, has the
    same local value; a grasp beside the bump has another."""
    critic = _critic()

    def local(state, a):
        x, gz, _ = critic.local_input(state, a)
        return critic.local1(x, gz).item()

    here = local(_state([(4, 4, 0.03)]), _at(4, 4, 0.01))
    there = local(_state([(9, 10, 0.03)]), _at(9, 10, 0.01))
    beside = local(_state([(4, 4, 0.03)]), _at(4, 6, 0.01))
    assert here == pytest.approx(there, abs=1e-6)
    assert abs(here - beside) > 1e-4
    # the twin values add the global MLP of (s, a); the target copy shares the functions
    q1, q2 = critic(_state([(4, 4, 0.03)]), _at(4, 4, 0.01))
    assert q1.item() != q2.item() and critic.Q1(_state([]), _at(4, 4, 0.01)).shape == (1, 1)
    target = copy.deepcopy(critic)
    s0, a0 = _state([]), _at(4, 4, 0.01)
    assert torch.equal(target(s0, a0)[0], critic(s0, a0)[0])
    assert not any("offsets" in k for k in critic.state_dict())


def test_training_flips_crops_and_evaluation_does_not():
    critic = _critic()
    state, a = _state([(6, 9, 0.04)]), _at(6, 8, 0.01)  # the bump one column off-centre
    x_eval, *_ = critic.local_input(state.expand(64, -1), a.expand(64, -1))
    assert torch.equal(x_eval, x_eval[:1].expand(64, -1, -1, -1))
    critic.train()
    torch.manual_seed(1)
    x_train, *_ = critic.local_input(state.expand(64, -1), a.expand(64, -1))
    flipped = ((x_train - x_eval).abs() > 1e-4).flatten(1).any(1).float().mean().item()
    assert 0.3 < flipped < 0.7  # about half flip left-right (the bump moves to the other side)


def test_scoring_many_actions_per_state_equals_the_repeated_states():
    """``score`` (what ranking candidates uses) samples each state's own heightmap at its
    actions' grasp points: the same values as forward on the states repeated, row by row."""
    critic = _critic()
    states = torch.cat([_state([(4, 4, 0.03)]), _state([(9, 10, 0.05), (2, 3, 0.02)])])
    torch.manual_seed(2)
    acts = torch.stack([_at(i, j, 0.01)[0] for i, j in [(4, 4), (9, 10), (2, 3), (5, 7)]])
    actions = torch.stack([acts, acts.flip(0)]) + 0.003 * torch.randn(2, 4, 3)
    q1, q2 = critic.score(states, actions)
    r1, r2 = critic(states.repeat_interleave(4, 0), actions.reshape(8, 3))
    assert q1.shape == (2, 4)
    assert torch.allclose(q1, r1.reshape(2, 4), atol=1e-6)
    assert torch.allclose(q2, r2.reshape(2, 4), atol=1e-6)
    assert (q1[0] - q1[1].flip(0)).abs().max() > 1e-4  # the two states' maps differ


@pytest.mark.parametrize("global_input", ["state", "none"])
def test_a_state_only_global_term_leaves_the_ranking_to_the_crop(global_input):
    torch.manual_seed(0)
    hm = Heightmap(cells=CELLS)
    critic = GraspMapCritic(
        S, 3, [16], CELLS, CROP, lambda s, a: (a, None), hm.grid_coords, global_input
    ).eval()
    state = _state([(4, 4, 0.03)])
    state[0, :S] = torch.tensor([0.5, -1.0, 2.0, 0.1])
    actions = torch.cat([_at(4, 4, 0.01), _at(4, 6, 0.01), _at(9, 9, 0.02)])
    q1, q2 = critic.score(state, actions[None])
    x, gz, _ = critic.local_input(state.expand(3, -1), actions)
    local1, local2 = critic.local1(x, gz)[:, 0], critic.local2(x, gz)[:, 0]
    offset = q1[0] - local1
    assert torch.allclose(offset, offset[:1].expand(3), atol=1e-6)  # the same for each action
    assert torch.allclose(q2[0] - local2, (q2[0] - local2)[:1].expand(3), atol=1e-6)
    if global_input == "none":
        assert offset.abs().max() < 1e-6
    else:
        assert offset.abs().max() > 1e-4
        assert critic.global1[0].weight.shape[1] == S  # it reads the state alone
    with pytest.raises(ValueError, match="global input"):
        GraspMapCritic(S, 3, [16], CELLS, CROP, lambda s, a: (a, None), hm.grid_coords, "sa")


def test_more_heads_give_more_values_and_the_policy_scores_their_min():
    torch.manual_seed(0)
    hm = Heightmap(cells=CELLS)
    critic = GraspMapCritic(
        S, 3, [16], CELLS, CROP, lambda s, a: (a, None), hm.grid_coords, heads=4
    ).eval()
    state = _state([(4, 4, 0.03)])
    actions = torch.cat([_at(4, 4, 0.01), _at(4, 6, 0.01), _at(9, 9, 0.02)])
    qs = critic.score(state, actions[None])
    assert len(qs) == 4 and all(q.shape == (1, 3) for q in qs)
    assert len({round(q[0, 0].item(), 6) for q in qs}) == 4  # four independent heads
    keys = {k.split(".")[0] for k in critic.state_dict()}
    assert keys == {f"{p}{i}" for p in ("local", "global") for i in range(1, 5)}
    # the twins keep sfujim's names, so two-head folders load as before
    twin = GraspMapCritic(S, 3, [16], CELLS, CROP, lambda s, a: (a, None), hm.grid_coords)
    assert {k.split(".")[0] for k in twin.state_dict()} == {
        "local1",
        "local2",
        "global1",
        "global2",
    }
    with pytest.raises(ValueError, match="grasp_map_heads"):
        GraspMapCritic(S, 3, [16], CELLS, CROP, lambda s, a: (a, None), hm.grid_coords, heads=1)


def test_the_flip_average_is_the_mean_over_the_four_mirror_images():
    critic = _critic()
    state, a = _state([(6, 9, 0.04), (5, 9, 0.02)]), _at(6, 8, 0.01)
    x, gz, _ = critic.local_input(state, a)
    mirrors = torch.cat([x, x.flip(2), x.flip(3), x.flip(2, 3)])
    want = critic.local1(mirrors, gz.repeat(4, 1)).mean() + critic._global(state[:, :S], a, 1)
    plain = critic.Q1(state, a)
    critic.flip_average = True
    assert critic.Q1(state, a).item() == pytest.approx(want.item(), abs=1e-6)
    assert abs(critic.Q1(state, a).item() - plain.item()) > 1e-5
    assert critic(state, a)[0].item() == pytest.approx(want.item(), abs=1e-6)


@pytest.fixture(scope="module")
def grasp_map_policy(encoded_reference, tmp_path_factory):
    root = tmp_path_factory.mktemp("gm")
    mars = root / "mars"
    assert train_cli.main([
        "--policy.type=mars", "--policy.hidden_dim=32", f"--dataset.root={encoded_reference}",
        f"--output_dir={mars}", "--steps=30", "--batch_size=8", "--log_every=10",
    ]) == 0  # fmt: skip
    out = root / "gm"
    args = [
        "--policy.type=mars_td3bc",
        f"--policy.mars_path={mars}",
        "--policy.grasp_map=true",
        "--policy.grasp_map_net=crop",
        "--policy.grasp_map_cells=24",
        "--policy.grasp_map_crop=9",
        "--policy.hidden_dims=[32,32]",
        "--policy.discount=0.0",
        f"--dataset.root={encoded_reference}",
        f"--output_dir={out}",
        "--steps=30",
        "--batch_size=8",
        "--log_every=10",
        "--save_every=0",
    ]
    assert train_cli.main(args) == 0
    return out


def test_a_grasp_map_policy_trains_reloads_and_acts_from_depth(grasp_map_policy):
    policy = load_pretrained(grasp_map_policy)
    assert policy.config.grasp_map and type(policy.critic).__name__ == "GraspMapCritic"
    assert policy.heightmap is not None and policy.heightmap.cells == 24
    d = torch.rand(2, 64, 64) * 0.3 + 0.5
    a = policy.predict_action_chunk({F.DEPTH: d})
    assert a.shape == (2, 16, policy.head.dim) and torch.all(a.abs() <= 1)
    assert torch.equal(a, load_pretrained(grasp_map_policy).predict_action_chunk({F.DEPTH: d}))
    with pytest.raises(ValueError, match="observation.depth"):
        policy.predict_action_chunk({F.ENV_STATE: torch.zeros(2, 512)})
    # the state the critic sees: the encoder's 512 dims, normalised, then the raw heightmap
    s = policy._state({F.DEPTH: d})
    assert s.shape == (2, 512 + 2 * 24 * 24)
    assert torch.equal(policy.normalize_state(s)[:, 512:], s[:, 512:])
    assert torch.allclose(policy.denormalize_state(policy.normalize_state(s)), s, atol=1e-5)


def test_flip_average_is_an_acting_override_of_a_grasp_map_folder(grasp_map_policy, tmp_path):
    from grasp_mars.policies.factory import PolicySpec, make_policy

    plain = make_policy(PolicySpec(path=str(grasp_map_policy), candidates=8))
    flip = make_policy(PolicySpec(path=str(grasp_map_policy), candidates=8, flip_average=True))
    assert not plain.model.critic.flip_average and flip.model.critic.flip_average
    assert flip.model.config.flip_average
    s = plain.model.normalize_state(plain.model._state({F.DEPTH: torch.rand(1, 64, 64) + 0.5}))
    acts = torch.rand(1, 5, plain.model.act_dim) * 2 - 1
    with torch.no_grad():
        q_plain, q_flip = plain.model.score(s, acts), flip.model.score(s, acts)
    assert (q_plain - q_flip).abs().max() > 1e-6  # the mirrors change the values
    with pytest.raises(ValueError, match="flip_average needs --policy.path"):
        make_policy(PolicySpec(type="oracle", flip_average=True))


def test_grasp_map_is_refused_for_single_step_policies(encoded_reference, tmp_path):
    bad = tmp_path / "bad"
    args = ["--policy.type=td3bc", "--policy.grasp_map=true"]
    rc = train_cli.main([*args, f"--dataset.root={encoded_reference}", f"--output_dir={bad}"])
    assert rc == 2 and not bad.exists()


def test_rank_heads_ranks_by_q1_alone_or_the_min_of_all(grasp_map_policy):
    """rank_heads=1: the candidates' score is Q1's value alone; 0: the min over every head; a
    count above the critic's heads is refused by the config."""
    policy = load_pretrained(grasp_map_policy)
    d = torch.rand(2, 64, 64) * 0.3 + 0.5
    with torch.no_grad():
        s_n = policy.normalize_state(policy._state({F.DEPTH: d}))
        cand = torch.rand(2, 5, policy.act_dim) * 2 - 1
        heads = policy.critic.score(s_n, cand)
        assert torch.equal(policy.score(s_n, cand), torch.stack(heads).min(0).values)
        policy.set_acting(rank_heads=1)
        assert torch.equal(policy.score(s_n, cand), heads[0])
    assert not torch.equal(heads[0], torch.stack(heads).min(0).values)
    with pytest.raises(ValueError, match="rank_heads must be in 0..2"):
        policy.set_acting(rank_heads=3)


# ---- the fully convolutional critic (grasp_map_net=fcn) -------------------------------------
FCN_CELLS = 48


def _fcn(heads: int = 2, bins: int = 12) -> GraspMapCritic:
    """An fcn critic whose action is the grasp pose (x, y, z, yaw) in world metres/radians."""
    torch.manual_seed(0)
    hm = Heightmap(cells=FCN_CELLS)
    return GraspMapCritic(
        S, 4, [16], FCN_CELLS, 17, lambda s, a: (a, None), hm.grid_coords, heads=heads,
        net="fcn", yaw_bins=bins,
    ).eval()  # fmt: skip


def _random_state(seed: int, batch: int = 2) -> torch.Tensor:
    g = torch.Generator().manual_seed(seed)
    hmap = torch.rand(batch, 2, FCN_CELLS, FCN_CELLS, generator=g)
    hmap[:, 0] *= 0.08
    hmap[:, 1] = (hmap[:, 1] > 0.3).float()
    return torch.cat([torch.randn(batch, S, generator=g), hmap.flatten(1)], 1)


def _on_nodes(critic, maps, bins, nodes) -> torch.Tensor:
    """Grasp poses (1, n, 4) on output nodes ``nodes`` (n, 2) of the maps' bins ``bins``, at
    the bins' yaws."""
    from grasp_mars.policies.td3bc.grasp_map import _rotation

    yaw = maps.yaws[torch.as_tensor(bins)]
    off = torch.as_tensor(nodes, dtype=torch.float32) * 2 * critic.cell_m
    xy = critic._centre_xy(off) + (off[:, None] @ _rotation(yaw).transpose(1, 2))[:, 0]
    return torch.cat([xy, torch.full((len(xy), 1), 0.02), yaw[:, None]], 1)[None]


def test_the_value_map_read_on_its_nodes_is_the_crop_value_exactly():
    """On an output node of a bin's map, at the bin's yaw, the map's features are the crop's
    (the same heightmap samples, the receptive field inside the crop); between nodes and bins
    they interpolate, close to the crop's."""
    critic = _fcn()
    state = _random_state(0, batch=1)
    maps = critic.value_maps(state)
    assert maps.features.shape[:3] == (1, 12, MapTrunk().features)
    g = _on_nodes(critic, maps, [0, 3, 7, 11, 5], [[10, -6], [0, 0], [-12, 4], [6, 14], [-3, -9]])
    hmap = critic.split(state)[1]
    on_map, on_crop = critic.read_features(maps, g), critic.crop_features(hmap, g)
    assert on_map.abs().mean() > 0.05
    assert torch.allclose(on_map, on_crop, atol=1e-5)
    q_map = critic.score(state, g, maps=maps)
    q_crop = critic.score(state, g)
    assert all(torch.allclose(a, b, atol=1e-5) for a, b in zip(q_map, q_crop, strict=True))
    # between nodes and between bins: interpolated, near the crop's value (and not equal)
    g2 = g.clone()
    g2[..., :2] += 0.002
    g2[..., 3] += 0.07
    gap = (critic.read_features(maps, g2) - critic.crop_features(hmap, g2)).abs()
    assert 1e-5 < gap.mean() < 0.2 * on_crop.abs().mean()


def test_the_fcn_value_turns_with_the_scene():
    """A scene turned a quarter turn, grasped at the turned point and yaw + pi/2, has the same
    value (the input is sampled in the grasp's frame); another yaw over an elongated bump is
    another value."""
    critic = _fcn()
    hmap = torch.zeros(1, 2, FCN_CELLS, FCN_CELLS)
    hmap[:, 1] = 1.0
    hmap[0, 0, 20:24, 14:30] = 0.03  # a bar along y
    # rot90: cell (i, j) moves to (n-1-j, i), the world turned a quarter turn about the centre
    turned = torch.rot90(hmap, 1, dims=(2, 3))
    c = critic._centre_xy(torch.zeros(1))
    p = torch.tensor([OX + 22 * critic.cell_m, OY + 22 * critic.cell_m])  # on the bar's axis
    q = c + torch.tensor([[0.0, -1.0], [1.0, 0.0]]) @ (p - c)
    pose = lambda xy, yaw: torch.tensor([[[xy[0], xy[1], 0.01, yaw]]])  # noqa: E731
    f = lambda h, g: critic.crop_features(h, g)  # noqa: E731
    for yaw in (0.0, 0.4, 1.2):
        a = f(hmap, pose(p, yaw))
        assert torch.allclose(a, f(turned, pose(q, yaw + torch.pi / 2)), atol=1e-4), yaw
    assert (f(hmap, pose(p, 0.0)) - f(hmap, pose(p, torch.pi / 2))).abs().max() > 1e-3


def test_fcn_heads_share_one_trunk_and_score_their_min():
    critic = _fcn(heads=3)
    keys = {k.split(".")[0] for k in critic.state_dict()}
    assert keys == {"trunk"} | {f"{p}{i}" for p in ("local", "global") for i in (1, 2, 3)}
    state = _random_state(1, batch=2)
    maps = critic.value_maps(state)
    g = torch.cat([_on_nodes(critic, maps, [2, 4, 6], [[1, 2], [3, -4], [0, 5]])] * 2)
    qs = critic.score(state, g, maps=maps)
    assert len(qs) == 3 and all(q.shape == (2, 3) for q in qs)
    assert (qs[0][0] - qs[0][1]).abs().max() > 1e-4  # each state reads its own maps


def test_fcn_bins_and_net_are_validated():
    from grasp_mars.policies.td3bc.configuration_td3bc import MarsTD3BCConfig

    with pytest.raises(ValueError, match="grasp_map_net"):
        MarsTD3BCConfig(grasp_map=True, grasp_map_net="unet")
    with pytest.raises(ValueError, match="grasp_map_yaw_bins"):
        MarsTD3BCConfig(grasp_map=True, grasp_map_yaw_bins=0)
    with pytest.raises(ValueError, match="flip_average"):
        MarsTD3BCConfig(grasp_map=True, flip_average=True)  # the fcn has no mirrored crops


@pytest.fixture(scope="module")
def fcn_policy(encoded_reference, tmp_path_factory):
    """A tiny mars_td3bc folder with the fcn grasp-map critic (the default net)."""
    root = tmp_path_factory.mktemp("fcn")
    mars = root / "mars"
    assert train_cli.main([
        "--policy.type=mars", "--policy.hidden_dim=32", f"--dataset.root={encoded_reference}",
        f"--output_dir={mars}", "--steps=30", "--batch_size=8", "--log_every=10",
    ]) == 0  # fmt: skip
    out = root / "fcn"
    assert train_cli.main([
        "--policy.type=mars_td3bc", f"--policy.mars_path={mars}", "--policy.grasp_map=true",
        "--policy.grasp_map_cells=24", "--policy.hidden_dims=[32,32]", "--policy.discount=0.0",
        "--policy.candidates=16", "--policy.refine_iters=1", f"--dataset.root={encoded_reference}",
        f"--output_dir={out}", "--steps=30", "--batch_size=8", "--log_every=10",
        "--save_every=0",
    ]) == 0  # fmt: skip
    return out


def test_an_fcn_policy_ranks_its_candidates_from_maps_computed_once(fcn_policy):
    """The folder acts with value maps: one trunk pass per decision (of every yaw bin at once)
    however many candidates and refinement rounds; the traced scoring gives the eager values
    on states and candidates it was not traced with; the decision is the same either way."""
    policy = load_pretrained(fcn_policy).eval()
    assert policy.config.grasp_map_net == "fcn" and policy.critic.net == "fcn"
    calls = []
    policy.critic.trunk.register_forward_hook(lambda *a: calls.append(a[1][0].shape[0]))
    d = torch.rand(2, 64, 64) * 0.3 + 0.5
    policy.reseed_candidates(0)
    chunk = policy.predict_action_chunk({F.DEPTH: d})
    assert chunk.shape == (2, 16, 5) and calls == [2 * policy.config.grasp_map_yaw_bins]
    with torch.inference_mode():
        s_n = policy.normalize_state(policy._state({F.DEPTH: d}))
        maps = policy.value_maps(s_n)
        for seed in (1, 2):  # the trace is made on the first, reused on the second
            g = torch.Generator().manual_seed(seed)
            cand = torch.rand(2, 7, policy.act_dim, generator=g) * 2 - 1
            traced = policy.score(s_n, cand, maps)
            policy.trace_scoring = False
            eager = policy.score(s_n, cand, maps)
            policy.trace_scoring = True
            assert torch.allclose(traced, eager, atol=1e-5) and traced.std() > 1e-4
    policy.trace_scoring = False
    policy.reseed_candidates(0)
    assert torch.allclose(policy.predict_action_chunk({F.DEPTH: d}), chunk, atol=1e-5)


def test_the_critic_values_the_data_at_its_executed_grasps_and_the_actor_at_its_own():
    """Within ``executed(action, poses, gates)``, forward of that very action tensor (TD3's
    critic loss) reads the given grasp poses; Q1 (the actor's loss), another tensor of the same
    values, and forward outside the context decode the action as always."""
    critic = _fcn()
    state = _random_state(3, batch=2)
    maps = critic.value_maps(state)
    on = _on_nodes(critic, maps, [1, 8], [[4, 4], [-6, 2]])[0]  # two grasp poses
    action = on.flip(0).clone()  # its own decoding (the identity here) grasps elsewhere
    gates = torch.tensor([[1.0], [0.0]])
    with critic.executed(action, on, gates):
        q1, q2 = critic(state, action)
        assert torch.allclose(critic.Q1(state, action), critic(state, action.clone())[0])
    eager = critic(state, action)
    s, hmap = critic.split(state)
    local = critic._local_terms(hmap, on[:, None])
    want = local(1) * gates + critic._global(s, action, 1)
    assert torch.allclose(q1, want, atol=1e-6)
    assert (q1[1] - critic._global(s, action, 1)[1]).abs() < 1e-6  # gate 0: no grasp term
    assert (q1[0] - eager[0][0]).abs() > 1e-4  # not the decoded grasp's value
    assert critic._executed is None


def test_executed_grasps_are_where_the_recorded_gripper_first_closed(fcn_policy, encoded_reference):
    """The poses the trainer fits the data's values at: each recorded chunk's waypoint where
    its gripper command first turns closed, in world metres, its yaw in radians; gate 0 for a
    chunk that never closes."""
    import numpy as np

    from grasp_mars.control.action_space import normalised_to_world
    from grasp_mars.data.chunks import input_states, load_chunks

    policy = load_pretrained(fcn_policy)
    chunks, cols = load_chunks(encoded_reference, (F.ENV_STATE, F.STATE))
    states = input_states(cols, False)
    poses, gates = policy.executed_grasps(chunks, states)
    wp = chunks.waypoints(5)
    checked = 0
    for i in range(len(chunks)):
        closed = wp[i, :, -1] > 0
        first = np.flatnonzero(closed)
        assert gates[i, 0].item() == float(len(first) > 0)
        if len(first):
            k = first[0]
            want = normalised_to_world(np.clip(wp[i, k, :3], -1, 1))
            assert np.allclose(poses[i, :3].numpy(), want, atol=1e-5)
            assert poses[i, 3].item() == pytest.approx(wp[i, k, 3] * np.pi / 2, abs=1e-5)
            checked += 1
    assert checked > 3
