"""The turning wrist: yaw in the action, IK at any yaw, the executor's unwrap, the scripted
policies' yaw."""

from types import SimpleNamespace

import numpy as np
import pytest

from grasp_mars.constants import ACTION_DIM, WORKSPACE_ORIGIN_WORLD_M, WORKSPACE_SIZE_M, YAW_INDEX
from grasp_mars.control.action_space import (
    canonical_yaw,
    full_action,
    normalised_to_yaw,
    unwrap_yaw,
    with_schedule,
    world_to_normalised,
    yaw_to_normalised,
)
from grasp_mars.control.executor import Executor
from grasp_mars.control.kinematics import topdown_rotation
from grasp_mars.geometry import hand_yaw
from grasp_mars.policies.scripted import (
    OracleConfig,
    OraclePolicy,
    grasp_candidates,
    grasp_sequence_world,
    principal_yaw,
)
from grasp_mars.sim.robot import OBSERVE_Q_RAD


def test_canonical_yaw_is_the_jaws_half_turn_and_normalises_both_ways():
    """yaw and yaw + pi are one grasp: both map to the same value in [-pi/2, pi/2)."""
    y = np.array([0.3, 0.3 + np.pi, 0.3 - np.pi, np.pi / 2, -np.pi / 2, 2.0])
    c = canonical_yaw(y)
    assert np.all((c >= -np.pi / 2) & (c < np.pi / 2))
    np.testing.assert_allclose(c[:3], 0.3)
    assert c[3] == pytest.approx(-np.pi / 2) and c[4] == pytest.approx(-np.pi / 2)
    assert c[5] == pytest.approx(2.0 - np.pi)
    a = np.linspace(-0.99, 0.99, 7)
    np.testing.assert_allclose(yaw_to_normalised(normalised_to_yaw(a)), a, atol=1e-12)


def test_unwrap_turns_the_wrist_the_short_way_and_stays_in_range():
    """Yaws that cross the wrap (+-pi/2) turn the wrist by the small angle, never a half turn,
    and a long drift in one direction is folded back within +-pi."""
    crossing = normalised_to_yaw(np.array([0.9, 0.97, -0.97, -0.9]))
    w = unwrap_yaw(crossing, yaw_now_rad=normalised_to_yaw(0.9))
    assert np.abs(np.diff(w)).max() < 0.15
    np.testing.assert_allclose(canonical_yaw(w), canonical_yaw(crossing), atol=1e-12)
    drift = np.arange(1, 20) * 0.4  # keeps turning the same way
    w = unwrap_yaw(canonical_yaw(drift), 0.0)
    assert np.abs(w).max() <= np.pi + 1e-9
    np.testing.assert_allclose(canonical_yaw(w), canonical_yaw(drift), atol=1e-9)


def test_full_action_gives_every_layout_five_columns():
    """A hand alone gets yaw 0 and the 4-phase commands, a fixed wrist's waypoint yaw 0."""
    hand = np.full((16, 3), 0.1, np.float32)
    a3 = full_action(hand)
    a4 = full_action(with_schedule(hand))
    assert a3.shape == a4.shape == (16, ACTION_DIM)
    np.testing.assert_array_equal(a3, a4)
    assert not a3[:, YAW_INDEX].any()
    a5 = with_schedule(hand, 0.4)
    assert full_action(a5) is a5 and np.all(a5[:, YAW_INDEX] == np.float32(0.4))
    with pytest.raises(ValueError, match="3, 4 or 5"):
        full_action(np.zeros((16, 6)))


def test_ik_at_any_yaw_within_1mm_and_1mrad_over_the_workspace(kin):
    """FK(IK(x, yaw)) lands within 1 mm and 1 mrad of the target, top-down, over a workspace
    grid at yaws across the half turn and beyond it (one batched solve per yaw)."""
    axes = [np.linspace(o, o + WORKSPACE_SIZE_M, 3) for o in WORKSPACE_ORIGIN_WORLD_M]
    targets = np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, 3)
    targets[:, 2] = np.maximum(targets[:, 2], 0.01)
    for yaw in (-np.pi / 2, -0.7, 0.0, 0.4, np.pi / 2 - 1e-3, 2.5):
        yaws = np.full(len(targets), yaw)
        res = kin.ik_topdown(targets, yaws, OBSERVE_Q_RAD)
        pos, rot = kin.fk(res.q_rad)
        assert np.linalg.norm(pos - targets, axis=1).max() < 1e-3, yaw
        assert np.abs(rot - topdown_rotation(yaws)).max() < 1e-3, yaw
        assert res.converged.all() and np.all(res.q_rad <= kin.q_high_rad + 1e-9)


def a_sequence(arm, yaw: float):
    pick = np.array([0.42, 0.03, 0.02])
    hand = world_to_normalised(grasp_sequence_world(arm.tcp_position_world(), pick))
    return with_schedule(hand.astype(np.float32), yaw)


def test_the_executor_turns_the_hand_to_each_waypoint_s_yaw(fake_arm):
    """A sequence at normalised yaw 0.6 ends with the hand at 0.6 * pi/2 about world z; the
    reached positions stay within 1 mm."""
    ex = Executor(fake_arm, kinematics=fake_arm.kin)
    rec = ex.execute(a_sequence(fake_arm, 0.6))
    _, rot = fake_arm.kin.fk(fake_arm.q)
    assert float(canonical_yaw(hand_yaw(rot[0]))) == pytest.approx(0.6 * np.pi / 2, abs=1e-3)
    assert np.linalg.norm(rec.reached_world_m - rec.commanded_world_m, axis=1).max() < 1e-3
    np.testing.assert_allclose(canonical_yaw(rec.commanded_yaw_rad), 0.6 * np.pi / 2, atol=1e-6)


def test_a_yaw_across_the_wrap_turns_the_wrist_a_little(fake_arm):
    """From yaw 0.95 to -0.95 (normalised: 9 degrees apart through +-90) the last joint turns by
    about 0.16 rad, not by the ~3 rad a plain reading of the two numbers would ask."""
    ex = Executor(fake_arm, kinematics=fake_arm.kin)
    ex.execute(a_sequence(fake_arm, 0.95))
    q_before = fake_arm.q.copy()
    seq = a_sequence(fake_arm, -0.95)
    seq[:, :3] = world_to_normalised(fake_arm.tcp_position_world())  # stay put, only turn
    seq[:, -1] = seq[0, -1]
    ex.execute(seq)
    assert abs(fake_arm.q[5] - q_before[5]) < 0.2


def test_a_fixed_wrist_holds_yaw_0_whatever_the_action_says(fake_arm):
    """With the wrist off the hand stays at yaw 0 and the record says yaw 0 was executed."""
    ex = Executor(fake_arm, kinematics=fake_arm.kin, wrist=False)
    rec = ex.execute(a_sequence(fake_arm, 0.6))
    _, rot = fake_arm.kin.fk(fake_arm.q)
    assert abs(float(hand_yaw(rot[0]))) < 1e-3
    assert not rec.target_norm[:, YAW_INDEX].any()


def a_bar(angle_rad: float, length=0.12, width=0.025, height=0.025, centre=(0.45, 0.0)):
    """Vertices of a box lying on the table, its long axis at ``angle_rad`` from world x."""
    g = np.stack(
        np.meshgrid(
            np.linspace(-length / 2, length / 2, 13),
            np.linspace(-width / 2, width / 2, 5),
            np.linspace(0.0, height, 5),
            indexing="ij",
        ),
        -1,
    ).reshape(-1, 3)
    c, s = np.cos(angle_rad), np.sin(angle_rad)
    xy = g[:, :2] @ np.array([[c, s], [-s, c]]) + np.asarray(centre)
    return np.c_[xy, g[:, 2]]


@pytest.mark.parametrize("angle", [0.0, 0.5, -1.1, np.pi / 2])
def test_the_oracle_closes_the_jaws_across_a_bar_s_narrow_side(angle):
    """Over a bar lying at any angle, the oracle's jaws close across it (yaw = the bar's angle,
    mod pi) and its grasp is the bar's width; a fixed wrist closes along y, where a bar lying
    along y is as long as it is (too wide for the gripper)."""
    bar = SimpleNamespace(name="bar", vertices_world_m=a_bar(angle))
    c = grasp_candidates([bar], wrist=True)[0]
    assert abs(float(canonical_yaw(c.yaw_rad - angle))) < 0.05
    assert c.width_m == pytest.approx(0.025, abs=0.004)
    fixed = grasp_candidates([bar], wrist=False)[0]
    assert fixed.yaw_rad == 0.0
    if angle == np.pi / 2:
        assert fixed.width_m > 0.1
    obs = SimpleNamespace(objects=[bar], wrist=True, gripper_closed=False)
    policy = OraclePolicy()
    plan = policy.plan(obs, np.array([0.45, -0.33, 0.2]), 0.0)
    assert plan.yaw_source == "axis"
    np.testing.assert_allclose(plan.seq[:, YAW_INDEX], yaw_to_normalised(c.yaw_rad), atol=1e-6)


def test_principal_yaw_reads_the_second_moments():
    """Points spread along 30 degrees: the jaws close across them, at yaw 30 degrees."""
    rng = np.random.default_rng(0)
    t = rng.normal(size=(500, 2)) * [0.05, 0.01]
    a = np.radians(30)
    xy = t @ np.array([[np.cos(a), np.sin(a)], [-np.sin(a), np.cos(a)]])
    assert principal_yaw(xy) == pytest.approx(a, abs=0.03)


def test_the_oracle_plans_its_next_grasp_once_the_queued_one_has_released():
    """Cut after 10 waypoints (closed, carrying), the oracle's window is what is left of its plan
    held at its last waypoint, no next plan yet; once what is left no longer acts the gripper the
    next plan follows it. plan_after_release=false plans at once, from where the queue ends."""
    bar = SimpleNamespace(name="bar", vertices_world_m=a_bar(0.4))
    other = SimpleNamespace(name="cube", vertices_world_m=a_bar(0.0, 0.03, 0.03, 0.03, (0.5, 0.1)))
    obs = SimpleNamespace(
        objects=[bar, other],
        wrist=True,
        gripper_closed=False,
        tcp_world_m=np.array([0.45, -0.33, 0.2]),
        tcp_yaw_rad=0.0,
    )
    ran = lambda n: SimpleNamespace(  # noqa: E731
        record=SimpleNamespace(
            valid=np.arange(16) < n,
            gripper_stop=np.zeros(16, bool),
            gripper_closed=np.zeros(16, bool),
        ),
        success_at=None,
    )
    policy = OraclePolicy()
    policy.reset(np.random.default_rng(0))
    first = policy.select_sequence(obs)
    policy.feedback(ran(10))
    obs.gripper_closed = True
    w = policy.select_sequence(obs)
    np.testing.assert_array_equal(w[:6], first[10:])
    assert np.all(w[6:] == first[15]) and len(policy._plans) == 1
    assert policy.yaw_sources()[6:].tolist() == [4] * 10  # "hand": holding
    policy.feedback(ran(6))  # the release ran: the next plan now
    obs.gripper_closed = False
    nxt = policy.select_sequence(obs)
    assert len(policy._plans) == 1 and nxt[7, -1] > 0 and not np.all(nxt == first[15])
    eager = OraclePolicy(OracleConfig(plan_after_release=False))
    eager.reset(np.random.default_rng(0))
    eager.select_sequence(obs)
    eager.feedback(ran(10))
    obs.gripper_closed = True
    w = eager.select_sequence(obs)
    assert len(eager._plans) == 2 and not np.all(w[6:] == w[5])
