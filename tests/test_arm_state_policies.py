"""Learned policies for intermittent control at any interval: they read the robot's own state
(``observation.state``) beside the image embedding and output the gripper command with every
waypoint; the grasp-map critic values a sequence where it closes, and a grasp cut before it
opened takes the recorded rewards that follow (``hold_return``)."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from conftest import train_tiny_mars

from grasp_mars.cli import train as train_cli
from grasp_mars.constants import GRIPPER_MAX_OPENING_M, HORIZON, WORKSPACE_ORIGIN_WORLD_M
from grasp_mars.data import features as F
from grasp_mars.data.chunks import build_chunks, input_states
from grasp_mars.perception.heightmap import Heightmap
from grasp_mars.policies.factory import load_pretrained
from grasp_mars.policies.learned import LearnedPolicy
from grasp_mars.policies.mars import MarsPolicy
from grasp_mars.policies.mars.configuration_mars import MarsConfig
from grasp_mars.policies.mars.modeling_mars import transition_scale
from grasp_mars.policies.td3bc.configuration_td3bc import MarsTD3BCConfig, TD3BCConfig
from grasp_mars.policies.td3bc.grasp_map import GraspMapCritic
from grasp_mars.policies.td3bc.modeling_td3bc import first_close
from grasp_mars.training.td3bc import Transitions

SMALL = ["--policy.hidden_dims=[32,32]", "--batch_size=16", "--log_every=25", "--save_every=0"]
OPEN, CLOSED = -1.0, 1.0


def _cols(interactions: list[tuple[int, list[float]]]) -> dict[str, np.ndarray]:
    """One episode of interactions, each ``(executed waypoints, gripper commands)``."""
    rows = []
    for i, (n, grip) in enumerate(interactions):
        for k in range(n):
            rows.append((i, k, grip[k]))
    n = len(rows)
    action = np.zeros((n, 5), np.float32)
    action[:, :3] = np.arange(n)[:, None] / 100
    action[:, 3] = 0.25  # the yaw
    action[:, 4] = [g for _, _, g in rows]
    return {
        F.ACTION: action,
        F.FRESH: np.array([k == 0 for _, k, _ in rows]),
        F.REWARD: np.zeros(n, np.float32),
        F.DONE: np.zeros(n, bool),
        F.SUCCESS: np.zeros(n, bool),
        F.INTERACTION_INDEX: np.array([i for i, _, _ in rows]),
        F.WAYPOINT_INDEX: np.array([k for _, k, _ in rows]),
        "episode_index": np.zeros(n, np.int64),
    }


FOUR_PHASE = [OPEN] * 7 + [CLOSED] * 8 + [OPEN]


def test_chunks_give_the_gripper_beside_the_hand_and_whether_a_grasp_is_in_progress():
    # cut at 10 (closed after 7: holding at the next observation), then a whole sequence
    chunks = build_chunks(_cols([(10, FOUR_PHASE), (16, FOUR_PHASE)]))
    w = chunks.waypoints(4)
    assert w.shape == (2, HORIZON, 4)
    np.testing.assert_array_equal(w[..., :3], chunks.waypoints(3))
    full = chunks.waypoints(5)
    np.testing.assert_array_equal(full[..., [0, 1, 2, 4]], w)
    np.testing.assert_array_equal(full[0, :10, 3], 0.25)  # the yaw, beside the hand
    np.testing.assert_array_equal(w[0, :10, 3], FOUR_PHASE[:10])
    assert w[0, 10:].sum() == 0  # padding
    assert chunks.closed_at_end().tolist() == [True, False]
    with pytest.raises(ValueError, match="3, 4 or 5"):
        chunks.waypoints(6)


def test_plan_chunks_join_what_observations_cut_into_the_recording_policy_s_plans():
    from grasp_mars.data.chunks import plan_columns

    stream = FOUR_PHASE * 2 + FOUR_PHASE[:5]  # two whole plans, the third cut by the budget
    cuts = [5, 11, 9, 12]  # the observations' intervals
    interactions, k = [], 0
    for c in cuts:
        interactions.append((c, stream[k : k + c]))
        k += c
    cols = _cols(interactions)
    plans = build_chunks(plan_columns(cols))
    assert len(build_chunks(cols)) == 4 and len(plans) == 3
    assert plans.mask.sum(1).tolist() == [16, 16, 5]
    assert plans.start.tolist() == [0, 16, 32] and plans.next_start.tolist() == [16, 32, -1]
    np.testing.assert_array_equal(plans.frames[1], np.arange(16, 32))
    np.testing.assert_array_equal(plans.gripper[0], FOUR_PHASE)
    bad = _cols([(16, [OPEN] * 16)])
    with pytest.raises(ValueError, match="4-phase plans"):
        plan_columns(bad)


def test_input_states_append_the_robot_state_to_the_embedding():
    cols = {F.ENV_STATE: np.ones((3, 5)), F.STATE: np.arange(15).reshape(3, 5)}
    assert input_states(cols, False).shape == (3, 5)
    s = input_states(cols, True)
    assert s.shape == (3, 10) and s.dtype == np.float32
    np.testing.assert_array_equal(s[:, 5:], cols[F.STATE])
    fixed = input_states(cols, True, yaw=False)  # a fixed wrist reads no yaw
    np.testing.assert_array_equal(fixed[:, 5:], cols[F.STATE][:, [0, 1, 2, 4]])


def test_a_grasp_in_progress_takes_the_recorded_rewards_until_the_gripper_opens():
    tr = Transitions(
        state=np.arange(6),
        next_state=np.arange(1, 7),
        action=np.zeros((6, 2), np.float32),
        reward=np.array([0.0, 1.0, 2.0, 0.5, 4.0, 8.0], np.float32),
        done=np.array([False, False, False, True, False, True]),
        episode=np.array([0, 0, 0, 0, 1, 1]),
        # closed after 0 and 1 (cut mid-grasp), open after 2; closed at round 0's end
        holding=np.array([True, True, False, True, True, False]),
    )
    np.testing.assert_allclose(tr.hold_returns(), [3.0, 3.0, 2.0, 0.5, 12.0, 8.0])
    with pytest.raises(ValueError, match="discount=0"):
        TD3BCConfig(hold_return=True, discount=0.99)


def test_first_close_is_where_an_open_gripper_closes():
    cmd = torch.tensor(
        [
            [-1, -1, 1, 1, -1],  # closes at 2
            [1, 1, -1, -1, -1],  # closed already: holding, then opens
            [1, -1, 1, 1, 1],  # closed already, opens, closes again at 2
            [1, 1, -1, -1, -1],  # open before: closes at 0
            [-1, -1, -1, -1, -1],  # never
        ],
        dtype=torch.float32,
    )
    before = torch.tensor([False, True, True, False, False])
    idx, closes = first_close(cmd, before)
    assert closes.tolist() == [True, False, True, True, False]
    assert idx[closes].tolist() == [2, 2, 0]


def test_the_crop_counts_only_for_a_sequence_that_closes():
    torch.manual_seed(0)
    cells, crop, s_dim = 16, 5, 4
    hm = Heightmap(cells=cells)
    gate = {"value": torch.ones(1, 1)}
    critic = GraspMapCritic(
        s_dim, 3, [16], cells, crop, lambda s, a: (a, gate["value"]), hm.grid_coords
    ).eval()
    state = torch.zeros(1, s_dim + 2 * cells * cells)
    bumpy = state.clone()
    bumpy[0, s_dim : s_dim + cells * cells] = torch.rand(cells * cells) * 0.05
    a = torch.tensor([[0.45, 0.0, 0.02]])
    with torch.no_grad():
        assert not torch.allclose(critic.Q1(state, a), critic.Q1(bumpy, a))
        gate["value"] = torch.zeros(1, 1)
        flat, bump = critic.Q1(state, a), critic.Q1(bumpy, a)
        scored = critic.score(bumpy, a[:, None])
    assert torch.allclose(flat, bump)  # the crop no longer matters: only the global term
    assert torch.allclose(scored[0], bump[0])


def test_v_is_the_hand_path_alone():
    u = torch.rand(2, HORIZON, 5) * 2 - 1
    flipped = u.clone()
    flipped[..., 3:] = -flipped[..., 3:]  # the yaw and the gripper are not the hand's path
    assert torch.allclose(transition_scale(u), transition_scale(u[..., :3]))
    assert torch.allclose(transition_scale(u), transition_scale(flipped))


def test_mars_never_drops_the_robot_state_out():
    mars = MarsPolicy(MarsConfig(state_dim=6, robot_state=True, state_dropout=0.9)).train()
    torch.manual_seed(0)
    x = mars._drop(torch.ones(64, 10))
    assert torch.all(x[:, 6:] == 1.0)
    assert (x[:, :6] == 0).float().mean() > 0.5


@pytest.fixture(scope="module")
def arm_mars(encoded_reference, tmp_path_factory):
    out = tmp_path_factory.mktemp("arm_mars") / "m"
    return train_tiny_mars(
        encoded_reference, out, "--policy.robot_state=true", "--policy.action_dim=5"
    )


@pytest.fixture(scope="module")
def arm_policies(encoded_reference, arm_mars, tmp_path_factory):
    root = tmp_path_factory.mktemp("arm_td3bc")
    common = [f"--dataset.root={encoded_reference}", *SMALL, "--steps=60"]
    kinds = {
        "mars_td3bc": [
            f"--policy.mars_path={arm_mars}",
            "--policy.grasp_map=true",
            "--policy.grasp_map_cells=16",
            "--policy.grasp_map_crop=5",
            "--policy.discount=0",
            "--policy.hold_return=true",
        ],
        "multistep_td3bc": ["--policy.gripper=true"],
        "td3bc": ["--policy.gripper=true"],
    }
    out = {}
    for kind, extra in kinds.items():
        args = [f"--policy.type={kind}", "--policy.robot_state=true", *common, *extra]
        assert train_cli.main([*args, f"--output_dir={root / kind}"]) == 0, kind
        out[kind] = root / kind
    return out


def test_the_analysis_of_a_mars_with_the_gripper_scores_hand_and_command(
    arm_mars, encoded_reference, tmp_path
):
    """grasp-mars-analyze-mars on a 4-d MARS: the hand error from x, y, z alone, and the share
    of decoded gripper commands that are the recorded ones."""
    from grasp_mars.analysis.mars_analysis import AnalyzeMarsConfig, PolicyPath, analyze_mars
    from grasp_mars.data.loading import DatasetSpec

    cfg = AnalyzeMarsConfig(
        policy=PolicyPath(path=str(arm_mars)),
        dataset=DatasetSpec(root=str(encoded_reference)),
        output_dir=str(tmp_path / "a"),
    )
    res = analyze_mars(cfg)
    assert 0 < res["recon_error_cm"] < 100 and len(res["recon_error_per_waypoint_cm"]) == 16
    assert 0.0 <= res["gripper_command_accuracy"] <= 1.0


def _obs(depth_m: np.ndarray, state: torch.Tensor):
    class Obs:
        pass

    obs = Obs()
    obs.depth_m, obs.state = depth_m, state[0].numpy()
    return obs


def test_policies_read_the_arm_state_and_output_the_gripper(arm_policies):
    d = torch.rand(1, 64, 64) * 0.3 + 0.5
    for kind, path in arm_policies.items():
        policy = load_pretrained(path)
        assert policy.config.robot_state and policy.config.gripper, kind
        open_ = {
            F.DEPTH: d,
            F.STATE: torch.tensor([[0.45, 0.0, 0.2, 0.0, GRIPPER_MAX_OPENING_M]]),
        }
        held = {F.DEPTH: d, F.STATE: torch.tensor([[0.45, 0.1, 0.1, 0.0, 0.03]])}
        a = policy.predict_action_chunk(open_)
        assert a.shape == (1, HORIZON, 5) and torch.all(a.abs() <= 1), kind
        assert not torch.equal(a, policy.predict_action_chunk(held)), kind  # it reads the state
        with pytest.raises(ValueError, match=F.STATE):
            policy.predict_action_chunk({F.DEPTH: d})
        # in the round loop, the gripper is the policy's own, not the 4-phase commands
        seq = LearnedPolicy(policy).select_sequence(_obs(d[0].numpy(), open_[F.STATE]))
        assert seq.shape == (HORIZON, 5)
        np.testing.assert_allclose(seq, a[0].numpy(), atol=1e-6)


def test_a_mars_without_the_robot_state_is_refused_in_one_line(encoded_reference, tmp_path, capsys):
    mars = train_tiny_mars(encoded_reference, tmp_path / "plain_mars", steps=5)
    capsys.readouterr()
    rc = train_cli.main(
        [
            "--policy.type=mars_td3bc",
            "--policy.robot_state=true",
            f"--policy.mars_path={mars}",
            f"--dataset.root={encoded_reference}",
            f"--output_dir={tmp_path / 'p'}",
            *SMALL,
            "--steps=5",
        ]
    )
    err = capsys.readouterr().err.strip().splitlines()
    assert rc != 0 and len(err) == 1 and "robot_state" in err[0]


class _FakeModel:
    """A model that decides the 4-phase plan of ``plans`` in turn and records the robot states
    it was asked in."""

    name = "mars_td3bc"

    def __init__(self, plans):
        from types import SimpleNamespace

        from grasp_mars.policies.td3bc.configuration_td3bc import Selection

        self.config = SimpleNamespace(
            type="mars_td3bc", robot_state=True, dense_every_waypoints=None, selection=Selection()
        )
        self.encoder = SimpleNamespace(config=SimpleNamespace(height=8, width=8))
        self.plans, self.asked = list(plans), []

    def eval(self):
        return self

    def predict_action_chunk(self, batch):
        self.asked.append(batch[F.STATE][0].numpy().copy())
        return torch.as_tensor(self.plans.pop(0))[None]


def _plan(x: float) -> np.ndarray:
    p = np.zeros((HORIZON, 5), np.float32)
    p[:, 0] = x + np.arange(HORIZON) / 100
    p[:, 3] = 0.3  # the yaw
    p[:, 4] = FOUR_PHASE
    return p


def _result(ran: int):
    from types import SimpleNamespace

    return SimpleNamespace(record=SimpleNamespace(valid=np.arange(HORIZON) < ran))


def test_follow_runs_each_decided_sequence_to_its_end_across_observations():
    from grasp_mars.control.action_space import normalised_to_world

    a, b = _plan(-0.5), _plan(0.2)
    model = _FakeModel([a, b, _plan(0.4)])
    policy = LearnedPolicy(model, "follow")
    policy._something_to_pick = lambda obs: True
    obs = _obs(np.zeros((8, 8), np.float32), torch.tensor([[0.45, 0.0, 0.2, 0.0, 0.089]]))
    obs.gripper_closed = False
    np.testing.assert_array_equal(policy.select_sequence(obs), a)
    policy.feedback(_result(5))
    # what is left still closes (after waypoint 7): no new decision, the window holds at its end
    w = policy.select_sequence(obs)
    np.testing.assert_array_equal(w[:11], a[5:])
    assert np.all(w[11:] == a[-1]) and len(model.asked) == 1
    policy.feedback(_result(6))
    obs.gripper_closed = True  # closed at waypoint 7; what is left still opens (at 15)
    w = policy.select_sequence(obs)
    np.testing.assert_array_equal(w[:5], a[11:])
    assert np.all(w[5:] == a[-1]) and len(model.asked) == 1
    policy.feedback(_result(3))
    # what is left (waypoints 14, 15) still opens; once it has, b is decided from the state now
    policy.select_sequence(obs)
    policy.feedback(_result(2))
    obs.gripper_closed = False
    obs.state = np.array([0.45, -0.33, 0.05, 0.0, 0.089], np.float32)
    w = policy.select_sequence(obs)
    np.testing.assert_array_equal(w, b)
    np.testing.assert_array_equal(model.asked[1], obs.state)
    # queued: b is decided from where the queue ends (a's last target, the gripper open)
    policy._queue.clear()
    policy._queue.push(a[12:])
    obs.gripper_closed = True
    model.plans = [b]
    policy.select_sequence(obs)  # a[12:] still opens: nothing decided
    assert len(model.asked) == 2
    policy._queue.clear()
    policy._queue.push(np.r_[a[15:], a[15:]])  # opened already: two holds over the box
    obs.gripper_closed = False
    w = policy.select_sequence(obs)
    np.testing.assert_array_equal(w[2:], b[:14])
    np.testing.assert_allclose(model.asked[2][:3], normalised_to_world(a[-1, :3]), atol=1e-6)
    assert model.asked[2][3] == pytest.approx(0.3 * np.pi / 2)  # the hand's yaw there
    assert model.asked[2][4] == pytest.approx(GRIPPER_MAX_OPENING_M)
    # under the fixed protocol every sequence runs whole: the same as replacing
    policy.feedback(_result(16))
    policy.reset(np.random.default_rng(0))
    assert len(policy._queue) == 0


def test_execution_is_checked():
    with pytest.raises(ValueError, match="replace"):
        LearnedPolicy(_FakeModel([]), "blend")
    with pytest.raises(ValueError, match="policy.execution must be one of"):
        MarsTD3BCConfig(execution="blend")


def test_a_folder_records_its_execution_and_the_flag_overrides_it():
    """A policy trained with --policy.execution=follow follows when evaluated alone (the
    shipped folder acts as the report's headline); --policy.execution=replace overrides it; a
    config of a folder trained before the field existed replaces (the paper's rule)."""
    model = _FakeModel([])
    assert LearnedPolicy(model).execution == "replace"  # no execution recorded
    model.config.execution = "follow"
    assert LearnedPolicy(model).execution == "follow"
    assert LearnedPolicy(model, "replace").execution == "replace"
    assert TD3BCConfig().execution == "replace"


def test_follow_waits_when_nothing_is_left_to_pick():
    from grasp_mars.control.action_space import world_to_normalised
    from grasp_mars.policies.learned import something_to_pick

    cell = 0.3 / 48
    h = np.zeros((48, 48))
    assert not something_to_pick(h, cell)
    h[10:12, 20:22] = 0.04  # a 4-cell blob 4 cm tall
    assert something_to_pick(h, cell)
    blob_xy = np.asarray(WORKSPACE_ORIGIN_WORLD_M[:2]) + np.r_[11.0, 21.0] * cell
    assert not something_to_pick(h, cell, hand_xy=blob_xy)  # in the closed gripper
    assert something_to_pick(h, cell, hand_xy=blob_xy + 0.1)
    h[:] = 0
    h[30, 30] = 0.05  # a speck of 1 cell is noise
    assert not something_to_pick(h, cell)

    model = _FakeModel([_plan(0.1)])
    policy = LearnedPolicy(model, "follow")
    policy._something_to_pick = lambda obs: False
    state = torch.tensor([[0.45, 0.0, 0.2, 0.4, 0.089]])
    obs = _obs(np.zeros((8, 8), np.float32), state)
    obs.gripper_closed = False
    w = policy.select_sequence(obs)
    assert not model.asked  # nothing decided: the arm holds where it is, at its yaw, open
    expected = np.r_[world_to_normalised(state[0, :3].numpy()), 0.4 / (np.pi / 2), -1.0]
    np.testing.assert_allclose(w, np.repeat(expected[None], HORIZON, 0), atol=1e-6)


def test_execution_applies_to_grasp_mars_folders_only():
    from grasp_mars.policies.factory import PolicySpec, make_policy

    with pytest.raises(ValueError, match="scripted policies follow"):
        make_policy(PolicySpec(type="oracle", execution="follow"))
