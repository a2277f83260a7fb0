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
CELL_FCN = WORKSPACE_SIZE_M / FCN_CELLS


def _fcn(heads: int = 2, bins: int = 12, trunk_channels: int = 16) -> GraspMapCritic:
    """An fcn critic whose action is the grasp pose (x, y, z, yaw) in world metres/radians."""
    torch.manual_seed(0)
    hm = Heightmap(cells=FCN_CELLS)
    return GraspMapCritic(
        S, 4, [16], FCN_CELLS, 17, lambda s, a: (a, None), hm.grid_coords, heads=heads,
        net="fcn", yaw_bins=bins, trunk_channels=trunk_channels,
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
    # every node inside the data's support (the third just beyond the heightmap's edge, within
    # the margin), where acting adds no penalty
    edge = critic._fn["grid_coords"](g[0, :, :2]).abs().amax(1)
    assert (edge > 1).tolist() == [False, False, True, False, False]
    assert not critic.outside_support(g[0]).any() and (maps.reach == 1).all()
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
    with pytest.raises(ValueError, match="grasp_map_channels"):
        MarsTD3BCConfig(grasp_map=True, grasp_map_channels=0)
    with pytest.raises(ValueError, match="flip_average"):
        MarsTD3BCConfig(grasp_map=True, flip_average=True)  # the fcn has no mirrored crops


def test_the_fcn_trunks_channels_are_a_setting():
    """--policy.grasp_map_channels sizes the trunk's four 3x3 convolutions; its features (what
    the heads read) keep their count."""
    wide, narrow = _fcn(), _fcn(trunk_channels=8)
    convs = [m for m in narrow.trunk.net if isinstance(m, torch.nn.Conv2d)]
    assert [c.out_channels for c in convs] == [8, 8, 8, 8, narrow.trunk.features]
    assert [c.out_channels for c in wide.trunk.net if isinstance(c, torch.nn.Conv2d)][:4] == [
        16
    ] * 4
    maps = narrow.value_maps(_random_state(1, batch=1))
    assert maps.features.shape[2] == wide.trunk.features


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


def _local_min(critic, state, poses, maps) -> torch.Tensor:
    """The min over the heads of the local term (the map's reading) at poses ``(1, n, 4)``."""
    terms = critic._local_terms(critic.split(state)[1], poses, maps)
    return torch.stack([terms(i) for i in range(1, critic.heads + 1)]).amin(0).reshape(-1)


def test_the_maps_top_poses_are_their_best_grasps_on_objects_apart():
    """``top_poses`` ranks every node of every bin over an object by its local value: the poses
    come best first, each over an object, inside the workspace and 2 cm from the others, and
    none of the object nodes it passed over (within that separation of none chosen) is
    better; an empty table proposes nothing."""
    from grasp_mars.policies.td3bc.grasp_map import PROPOSAL_SEPARATION_M

    critic = _fcn()
    hmap = torch.zeros(1, 2, FCN_CELLS, FCN_CELLS)
    hmap[:, 1] = 1.0
    hmap[0, 0, 10:14, 8:26] = 0.03  # a bar along y
    hmap[0, 0, 30:36, 30:36] = 0.05  # a block
    state = torch.cat([torch.zeros(1, S), hmap.flatten(1)], 1)
    maps = critic.value_maps(state)
    poses, real = critic.top_poses(maps, 6)
    assert poses.shape == (1, 6, 4) and real.all()
    q = _local_min(critic, state, poses, maps)
    assert (q[:-1] >= q[1:] - 1e-5).all()  # best first
    cells = ((poses[0, :, :2] - torch.tensor([OX, OY])) / critic.cell_m).floor().long()
    assert (hmap[0, 0, cells[:, 0], cells[:, 1]] > 0.01).all()
    assert (torch.pdist(poses[0, :, :2]) >= PROPOSAL_SEPARATION_M - 1e-6).all()
    # every object node of every bin, read as a grasp pose: none better than the best
    world = critic.node_world(maps)
    on = maps.heights[0] > 0.01
    xy = world[on]
    ri = on.nonzero()[:, 0]
    gz = (maps.heights[0][on] - 0.05).clamp_min(0.007)
    every = torch.cat([xy, gz[:, None], maps.yaws[ri, None]], 1)[None]
    q_all = _local_min(critic, state, every, maps)
    assert q_all.max() <= q[0] + 1e-5 and len(q_all) > 50
    empty = torch.cat([torch.zeros(1, S), torch.zeros(1, 2 * FCN_CELLS**2)], 1)
    assert not critic.top_poses(critic.value_maps(empty), 3)[1].any()


def test_map_proposals_are_the_scripted_grasps_at_the_maps_best_poses(fcn_policy, monkeypatch):
    """``--policy.map_proposals=M``: M candidates more, each the scripted grasp sequence from the
    hand to one of the maps' best poses, in the head's action space (for MARS, its encoder's
    mean); a row whose gripper is closed gets the actor's action instead."""
    from grasp_mars.policies.td3bc.modeling_td3bc import GraspPoint

    policy = load_pretrained(fcn_policy).eval()
    policy.set_acting(candidates=3, refine_iters=0, map_proposals=4)
    d = torch.rand(2, 64, 64) * 0.3 + 0.5
    with torch.inference_mode():
        s_n = policy.normalize_state(policy._state({F.DEPTH: d}))
        maps = policy.value_maps(s_n)
        action = policy.actor(s_n)
        seen = {}
        real_from = policy.head.from_sequences

        def capture(state, seq):
            seen["seq"] = seq
            return real_from(state, seq)

        monkeypatch.setattr(policy.head, "from_sequences", capture)
        prop = policy.map_proposals(s_n, action, 4, maps)
        poses, real = policy.critic.top_poses(maps, 4)
        seq = seen["seq"]
        assert seq.shape == (2, 4, 16, 5) and real.any()
        g, gate = GraspPoint(policy).of_sequence(seq.reshape(8, 16, 5), torch.zeros(8, dtype=bool))
        assert (gate == 1).all()
        ok = real.reshape(8)
        assert torch.allclose(g[ok, :3], poses.reshape(8, 4)[ok, :3], atol=1e-4)
        assert torch.allclose(g[ok, 3], poses.reshape(8, 4)[ok, 3], atol=1e-4)
        mars = policy.mars
        state = policy.denormalize_state(s_n)[:, : policy.config.input_dim]
        cond = state.repeat_interleave(4, 0)[:, None]
        z, v = mars.encode_latents(seq.reshape(8, 16, 5), torch.ones(8, 16, dtype=bool), cond)
        want = torch.cat([mars.unit_from_latent(z), mars.unit_from_scale(v)[:, None]], 1)
        want = torch.where(ok[:, None], want.clamp(-1, 1), action.repeat_interleave(4, 0))
        assert torch.allclose(prop.reshape(8, -1), want, atol=1e-5)
        cand, q = policy.candidates(s_n, action, 3, maps)
        assert cand.shape == (2, 1 + 4 + 3, policy.act_dim)
        assert torch.allclose(cand[:, 1:5], prop, atol=1e-6)
        monkeypatch.setattr(policy, "gripper_closed", lambda s: torch.tensor([True, False]))
        held = policy.map_proposals(s_n, action, 4, maps)
        assert torch.allclose(held[0], action[0].expand(4, -1))
        assert torch.allclose(held[1], prop[1], atol=1e-6)


def test_map_proposals_need_the_fcn_critic_and_count_as_candidates():
    from grasp_mars.policies.td3bc.configuration_td3bc import MarsTD3BCConfig

    with pytest.raises(ValueError, match="map_proposals needs the fcn"):
        MarsTD3BCConfig(grasp_map=True, grasp_map_net="crop", map_proposals=4)
    with pytest.raises(ValueError, match="map_proposals needs the fcn"):
        MarsTD3BCConfig(map_proposals=4)
    with pytest.raises(ValueError, match="map_proposals must be >= 0"):
        MarsTD3BCConfig(grasp_map=True, map_proposals=-1)


def _result(closed, stop, target, world, success_at=None):
    """An InteractionResult-like object of the waypoints given (the rest not executed)."""
    from types import SimpleNamespace

    import numpy as np

    n = len(closed)
    pad = lambda a, v: np.r_[np.asarray(a), np.full(16 - n, v)]  # noqa: E731
    tn = np.zeros((16, 5), np.float32)
    tn[:n] = target
    wm = np.zeros((16, 3))
    wm[:n] = world
    rec = SimpleNamespace(
        valid=pad([True] * n, False), gripper_closed=pad(closed, False),
        gripper_stop=pad(stop, False), target_norm=tn, commanded_world_m=wm,
    )  # fmt: skip
    return SimpleNamespace(record=rec, success_at=success_at)


def test_the_grasp_memory_keeps_the_closes_that_lifted_nothing():
    """A close starts a grasp at its commanded point and yaw; a success ends it well; the gripper
    opening before any success, or the next close, ends it as a failure."""
    import numpy as np

    from grasp_mars.rollout.context import GraspMemory

    m = GraspMemory()
    w = [[0.40, 0.01 * i, 0.02] for i in range(4)]
    t = np.zeros((4, 5))
    t[:, 3] = 0.5  # yaw pi/4
    m.update(_result([False, True, True, True], [False, True, False, False], t, w, success_at=2))
    assert len(m.failed) == 0  # lifted: a success
    m.update(_result([True, False, False, True], [False, True, False, True], t, w))
    assert len(m.failed) == 0  # the earlier grasp (succeeded) opened; a new close at 3 pends
    m.update(_result([True, True, False, False], [False, False, True, False], t, w))
    assert np.allclose(m.failed, [[0.40, 0.03, np.pi / 4]], atol=1e-6)  # opened on nothing
    m.update(_result([True, True], [True, False], t[:2], w[:2]))
    m.update(_result([True, True], [True, False], t[:2], w[:2]))  # closed again: one more fail
    assert len(m.failed) == 2 and np.allclose(m.failed[1], [0.40, 0.0, np.pi / 4], atol=1e-6)
    m.clear()
    assert m.failed.shape == (0, 3)


def test_failure_memory_ranks_candidates_near_a_failed_grasp_behind(fcn_policy):
    """With failure_memory, a candidate grasping within 3 cm of a remembered failure loses
    FAILURE_PENALTY per failure, the maps' proposals skip those spots, and forgetting (or
    failure_memory off) gives the plain values back."""
    from grasp_mars.policies.td3bc.modeling_td3bc import FAILURE_PENALTY, GraspPoint

    policy = load_pretrained(fcn_policy).eval()
    policy.set_acting(candidates=8, map_proposals=4, failure_memory=True)
    d = torch.rand(1, 64, 64) * 0.3 + 0.5
    with torch.inference_mode():
        s_n = policy.normalize_state(policy._state({F.DEPTH: d}))
        maps = policy.value_maps(s_n)
        action = policy.actor(s_n)
        cand = policy.candidates(s_n, action, 8, maps)[0]
        plain = policy.score(s_n, cand, maps)
        g = GraspPoint(policy)(s_n, cand[0])[0]
        failed = torch.stack([torch.cat([g[0, :2], g[0, 3:]])] * 2)  # two failures at one grasp
        policy.remember_failed(failed.numpy())
        near = ((g[:, :2] - g[0, :2]).norm(dim=1) < 0.03).float()
        assert torch.allclose(policy.score(s_n, cand, maps), plain - 2 * FAILURE_PENALTY * near)
        best, _ = policy.critic.top_poses(maps, 1)
        policy.remember_failed(best[0, :, [0, 1, 3]].numpy())
        again, _ = policy.critic.top_poses(maps, 1, avoid=policy.failed_xy())
        assert (again[0, 0, :2] - best[0, 0, :2]).norm() >= 0.03
        policy.remember_failed(None)
        assert torch.allclose(policy.score(s_n, cand, maps), plain)
        policy.remember_failed(failed.numpy())
        policy.set_acting(failure_memory=False)
        assert torch.allclose(policy.score(s_n, cand, maps), plain)


def test_acting_values_no_grasp_outside_the_datas_support():
    """Read from the maps (acting), a grasp outside the workspace or closing high in the air
    loses OUTSIDE_SUPPORT_PENALTY of local value (the padding's reading is an extrapolation);
    inside it the maps' value is the crop's, and training values (no maps) are never
    penalised."""
    from grasp_mars.policies.td3bc.grasp_map import (
        OUTSIDE_SUPPORT_PENALTY,
        SUPPORT_MARGIN_M,
        SUPPORT_MAX_Z_M,
    )

    critic = _fcn()
    state = _random_state(4, batch=1)
    maps = critic.value_maps(state)
    c = WORKSPACE_SIZE_M / 2
    poses = torch.tensor(
        [[
            [OX + c, OY + c, 0.02, 0.3],  # inside
            [OX + c, OY + c, SUPPORT_MAX_Z_M + 0.01, 0.3],  # in the air
            [OX + c, OY - SUPPORT_MARGIN_M - 0.01, 0.02, 0.3],  # beside the workspace
            [OX + WORKSPACE_SIZE_M + SUPPORT_MARGIN_M + 0.01, OY + c, 0.02, 0.0],
            [OX + WORKSPACE_SIZE_M + SUPPORT_MARGIN_M - 0.002, OY + c, 0.02, 0.0],  # margin
        ]]
    )  # fmt: skip
    acting = torch.stack(critic.score(state, poses, maps=maps))[:, 0]
    plain = torch.stack(critic.score(state, poses))[:, 0]
    out = torch.tensor([0.0, 1.0, 1.0, 1.0, 0.0])
    # (off the nodes the maps interpolate: near the crop's value, not equal)
    assert torch.allclose(acting, plain - OUTSIDE_SUPPORT_PENALTY * out, atol=0.02)
    # an empty table: no object within the open jaws' reach of any grasp
    hmap = torch.zeros(1, 2, FCN_CELLS, FCN_CELLS)
    hmap[:, 1] = 1.0
    hmap[0, 0, 10:13, 10:13] = 0.03  # one block, about 7 cm from the centre
    flat = torch.cat([torch.zeros(1, S), hmap.flatten(1)], 1)
    maps = critic.value_maps(flat)
    near = torch.tensor([[[OX + 12 * CELL_FCN, OY + 12 * CELL_FCN, 0.01, 0.0]] * 2])
    near[0, 1, :2] = torch.tensor([OX + c, OY + c])  # the centre: 7.5 cm from the block
    acting = torch.stack(critic.score(flat, near, maps=maps))[:, 0]
    plain = torch.stack(critic.score(flat, near))[:, 0]
    diff = plain - acting
    assert diff[:, 0].abs().max() < 0.02
    assert (diff[:, 1] - OUTSIDE_SUPPORT_PENALTY).abs().max() < 0.02
