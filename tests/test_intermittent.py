"""Intermittent control in the cell: the grasp belongs to the cell, not to a sequence (one
sequence closes, the next one lifts and places), and the scripted policies follow their plan
across cut sequences (phase-aware)."""

import numpy as np
import pytest

from grasp_mars.cell import CellConfig, GraspCell
from grasp_mars.policies.scripted import OraclePolicy, RandomConfig, RandomPolicy
from grasp_mars.rollout.loop import IntervalConfig, run_round
from grasp_mars.sim.scene import SceneConfig

CYLINDER = "sim_assets/primitives/cylinder_03.urdf"


@pytest.fixture(scope="module")
def cell():
    cell = GraspCell(
        CellConfig(scene=SceneConfig(layout="packed", objects=CYLINDER, num_objects=1))
    )
    yield cell
    cell.close()


def _observe(cell, policy, seed=5, move=True):
    cell.reset(np.random.default_rng(seed))
    policy.reset(np.random.default_rng(0))
    return cell.observe(move=move)[0]


@pytest.mark.parametrize("fresh_policy", [False, True])
def test_a_sequence_cut_mid_carry_is_replaced_and_the_object_still_placed(cell, fresh_policy):
    """Cut after waypoint 9 (closed at 7, lifting): the grasp is judged a success inside the
    cut sequence, the gripper stays closed, and the replacement carries the object to the box.
    The replacement is the rest of the oracle's plan, or (a policy that never saw the first
    sequence) a carry plan made because the gripper is closed. One attempt, one success."""
    oracle = OraclePolicy()
    obs = _observe(cell, oracle)
    first = cell.execute(oracle.select_sequence(obs), interrupted=True, cut=10)
    assert first.attempted and first.success and first.success_at in range(7, 10)
    assert first.removed == [] and cell.executor.closed and cell.grasp.held is not None
    oracle.feedback(first)
    policy = OraclePolicy() if fresh_policy else oracle
    obs = cell.observe(move=False)[0]
    assert obs.gripper_closed
    rest = policy.select_sequence(obs)
    second = cell.execute(rest)
    assert not second.attempted and not second.success
    assert len(second.removed) == 1 and not cell.executor.closed and cell.grasp is None


def test_a_close_that_lifts_nothing_is_an_attempt_and_no_success(cell):
    """Close high above the table and carry: an attempt, judged every waypoint, never a
    success (nothing rose between the fingers)."""
    oracle = OraclePolicy()
    obs = _observe(cell, oracle)
    seq = oracle.select_sequence(obs)
    seq[:, 2] = 0.9  # everything well above the object
    res = cell.execute(seq)
    assert res.attempted and not res.success and res.removed == []


@pytest.mark.parametrize(
    "interval",
    [IntervalConfig("fixed", 4), IntervalConfig("fixed", 8), IntervalConfig("random", 16)],
    ids=str,
)
@pytest.mark.parametrize("policy", [OraclePolicy, lambda: RandomPolicy(RandomConfig("depth"))])
def test_phase_aware_scripted_policies_clear_one_object_at_any_interval(cell, interval, policy):
    """The 4-phase plan spread over several sequences (4 waypoints each, 8, or U{1..16}) still
    picks the object and places it in the box: the cell judges the grasp, whichever sequence
    lifts it. The oracle then waits (nothing left to pick: no second attempt); the random
    policy's next plan may already have closed somewhere when the object lands."""
    policy = policy()
    result = run_round(cell, policy, seed=0, index=3, interval=interval)
    assert result.removed == 1 and result.successes == 1 and result.interactions > 1
    assert result.attempts == 1 if policy.name == "oracle" else result.attempts >= 1


def test_the_self_filter_removes_the_arms_pixels_and_nothing_else(cell):
    """With the hand low over the workspace the arm is in view: the filtered render is the far
    plane (no return) exactly where the arm's render proxies cover the scene and the arm-hidden
    render everywhere else, and the heightmap marks the covered cells unseen."""
    from grasp_mars.perception.heightmap import Heightmap

    oracle = OraclePolicy()
    _observe(cell, oracle)
    cell.execute(oracle.select_sequence(_observe(cell, oracle)), interrupted=True, cut=6)
    hidden = cell.camera.render_depth()
    with cell.robot.in_view():
        raw = cell.camera.render_depth()
        filtered = cell.camera.render_depth(filter_bodies=cell.robot.proxy_bodies)
    assert np.array_equal(cell.camera.render_depth(), hidden)  # the proxies parked again
    arm = raw != hidden
    assert arm.sum() > 30  # the arm is in the picture
    assert np.all(filtered[arm] == cell.config.camera.far_m)
    assert np.array_equal(filtered[~arm], hidden[~arm])
    cell.parked = False
    try:
        assert np.array_equal(cell.render(), filtered)
    finally:
        cell.parked = True
    hm = Heightmap(cell.config.camera, fill=False)
    seen_hidden, seen_filtered = hm(hidden)[1].bool(), hm(filtered)[1].bool()
    assert not (seen_filtered & ~seen_hidden).any() and (seen_hidden & ~seen_filtered).sum() > 5


def test_the_render_proxies_filter_as_the_arms_own_meshes(cell):
    """The self-filtered image of the low-polygon proxies equals that of the arm's own visual
    meshes but in a thin band along the arm's outline: over 12 arm poses covering 2-16 % of the
    image, every pixel that differs by more than 5 mm lies within 2 pixels of the arm's own
    silhouette, and they are 0.3 % of the image on average (the render times are make
    bench's)."""
    from scipy.ndimage import binary_dilation

    cell.reset(np.random.default_rng(5))
    rng = np.random.default_rng(3)
    robot, cam, far = cell.robot, cell.camera, cell.config.camera.far_m
    q0 = robot.arm_q_rad()
    shares, covered = [], []
    try:
        for _ in range(12):
            robot.reset(q0 + rng.normal(0.0, 0.35, 6))
            with robot.in_view():
                proxy = cam.render_depth(filter_bodies=robot.proxy_bodies)
            hidden = cam.render_depth()
            robot.set_visible(True)
            mesh = cam.render_depth(filter_bodies=(robot.body,))
            robot.set_visible(False)
            arm = (mesh == far) & (hidden != far)  # the arm's own silhouette
            differs = np.abs(proxy - mesh) > 0.005
            assert not (differs & ~binary_dilation(arm, iterations=2)).any()
            shares.append(float(differs.mean()))
            covered.append(float(arm.mean()))
    finally:
        robot.set_visible(False)
        robot.reset(q0)
    assert max(covered) > 0.02  # the arm is in view in some poses
    assert np.mean(shares) <= 0.005 and max(shares) > 0  # the proxies are not the meshes


class _Hold:
    """Holds the hand where it is, gripper open; records each sequence's executed length."""

    name = "hold"

    def __init__(self, every):
        self.observe_every = every
        self.lengths: list[int] = []

    def reset(self, rng):
        pass

    def select_sequence(self, obs):
        from grasp_mars.control.action_space import world_to_normalised

        hold = np.r_[world_to_normalised(np.asarray(obs.state)[:3]), 0.0, -1.0]
        return np.repeat(hold[None].astype(np.float32), 16, 0)

    def feedback(self, result):
        self.lengths.append(int(result.record.valid.sum()))


def test_dense_observation_adds_its_own_camera_to_the_intervals_observations(cell):
    """Under U{1..16} a dense-observation policy (observe_every 12) is observed when the
    interval ends or 12 waypoints pass, whichever comes first: the same interval draws, each
    capped at 12 (before, its 12 replaced the interval, so it observed less often than vanilla)."""
    interval = IntervalConfig(kind="random", max=16, waypoints=60)
    plain, dense = _Hold(None), _Hold(12)
    run_round(cell, plain, seed=3, index=0, interval=interval)
    run_round(cell, dense, seed=3, index=0, interval=interval)
    n = min(len(plain.lengths), len(dense.lengths)) - 1  # the last is cut by the budget
    assert n >= 3 and max(plain.lengths[:n]) > 12
    assert dense.lengths[:n] == [min(j, 12) for j in plain.lengths[:n]]
    fixed = _Hold(12)
    run_round(cell, fixed, seed=3, index=0, interval=IntervalConfig(waypoints=60))
    assert fixed.lengths[:-1] == [12] * (len(fixed.lengths) - 1)  # the protocol: every 12
