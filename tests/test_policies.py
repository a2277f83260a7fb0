import numpy as np
import pytest

from grasp_mars.cell import CellConfig, GraspCell
from grasp_mars.control.action_space import normalised_to_world, schedule_commands
from grasp_mars.policies.scripted import (
    OraclePolicy,
    RandomConfig,
    RandomPolicy,
    grasp_sequence_world,
)
from grasp_mars.rollout.loop import run_round
from grasp_mars.sim.scene import SceneConfig

CYLINDER = "sim_assets/primitives/cylinder_03.urdf"


@pytest.fixture(scope="module")
def one_object_cell():
    cell = GraspCell(
        CellConfig(scene=SceneConfig(layout="packed", objects=CYLINDER, num_objects=1))
    )
    cell.reset(np.random.default_rng(5))
    yield cell
    cell.close()


def test_grasp_sequence_has_the_four_phases():
    """Approach ends above the pick point, 7 is the pick point, 15 the release point."""
    start, pick = np.array([0.45, -0.33, 0.2]), np.array([0.4, 0.05, 0.03])
    w = grasp_sequence_world(start, pick)
    assert w.shape == (16, 3)
    assert np.allclose(w[7], pick)
    assert np.allclose(w[3, :2], pick[:2]) and w[3, 2] > pick[2] + 0.05
    assert np.allclose(w[15], [0.45, -0.33, 0.20])
    assert w[9, 2] > pick[2] + 0.05  # lifted before the carry


def test_depth_pick_lands_on_the_object(one_object_cell):
    """The depth-pixel random pick lies on the only object, not on the table."""
    obs, _ = one_object_cell.observe()
    verts = obs.objects[0].vertices_world_m
    policy = RandomPolicy(RandomConfig(pick="depth"))
    policy.reset(np.random.default_rng(0))
    for _ in range(10):
        p = policy.pick_point(obs)
        assert verts[:, 0].min() - 0.01 < p[0] < verts[:, 0].max() + 0.01
        assert verts[:, 1].min() - 0.01 < p[1] < verts[:, 1].max() + 0.01


def test_mix_picks_uniformly_in_its_share_and_jitters_depth_picks(one_object_cell):
    """pick=mix: about uniform_fraction of the picks land off the object (uniform), the rest on
    it; pick_jitter_m spreads depth picks around the object by about that std."""
    obs, _ = one_object_cell.observe()
    verts = obs.objects[0].vertices_world_m
    lo, hi = verts[:, :2].min(0) - 0.01, verts[:, :2].max(0) + 0.01

    def picks(**kw) -> np.ndarray:
        policy = RandomPolicy(RandomConfig(**kw))
        policy.reset(np.random.default_rng(1))
        return np.array([policy.pick_point(obs) for _ in range(300)])

    on = lambda p: np.all((p[:, :2] > lo) & (p[:, :2] < hi), axis=1)  # noqa: E731
    mixed = picks(pick="mix", uniform_fraction=0.4)
    off = 1.0 - on(mixed).mean()
    assert 0.28 < off < 0.45  # 0.4 uniform, of which a few land on the object by chance
    assert on(picks(pick="mix", uniform_fraction=0.0)).all()
    assert 1.0 - on(picks(pick="mix", uniform_fraction=1.0)).mean() > 0.85
    plain, jittered = picks(pick="depth"), picks(pick="depth", pick_jitter_m=0.02)
    spread = jittered[:, :2].std(0) ** 2 - plain[:, :2].std(0) ** 2
    assert np.all(np.sqrt(np.clip(spread, 0, None)) == pytest.approx(0.02, abs=0.006))
    with pytest.raises(ValueError, match="uniform_fraction"):
        RandomPolicy(RandomConfig(pick="mix", uniform_fraction=1.5))
    with pytest.raises(ValueError, match="pick_jitter_m"):
        RandomPolicy(RandomConfig(pick_jitter_m=-0.01))


def test_oracle_targets_the_object(one_object_cell):
    """The oracle's waypoint 7 is within the object's footprint, below its top."""
    obs, _ = one_object_cell.observe()
    policy = OraclePolicy()
    policy.reset(np.random.default_rng(0))
    pick = normalised_to_world(policy.select_sequence(obs)[7, :3].astype(np.float64))
    verts = obs.objects[0].vertices_world_m
    assert np.all(pick[:2] > verts[:, :2].min(0)) and np.all(pick[:2] < verts[:, :2].max(0))
    assert pick[2] < verts[:, 2].max()


def test_random_policy_bad_pick_is_refused():
    with pytest.raises(ValueError, match="pick"):
        RandomPolicy(RandomConfig(pick="everywhere"))
    with pytest.raises(ValueError, match="noise"):
        RandomPolicy(RandomConfig(noise="pink"))


def test_random_noise_spares_pick_and_release_and_smooth_is_smooth(one_object_cell):
    """Both noise kinds leave waypoints 7 and 15 on the template; smooth noise bends the path
    (second differences) far less than independent noise of the same std."""
    obs, _ = one_object_cell.observe()
    bends = {}
    for kind in ("smooth", "iid"):
        policy = RandomPolicy(RandomConfig(pick="uniform", noise=kind, waypoint_noise_m=0.01))
        devs = []
        for seed in range(30):
            policy.reset(np.random.default_rng(seed))
            raw = policy.select_sequence(obs).astype(np.float64)
            assert np.array_equal(raw[:, -1], schedule_commands())  # the noise spares the gripper
            raw = raw[:, :3]
            seq = normalised_to_world(raw)
            policy.reset(np.random.default_rng(seed))
            template = grasp_sequence_world(obs.tcp_world_m, policy.pick_point(obs))
            dev = seq - template
            if np.all(np.abs(raw) < 1.0):  # nothing clipped at the action bounds
                assert np.allclose(dev[[7, 15]], 0.0, atol=1e-6)
            devs.append(dev)
        devs = np.array(devs)
        assert 0.004 < np.sqrt((devs[:, :7] ** 2).mean()) < 0.012  # about 1 cm per axis
        bends[kind] = np.abs(np.diff(devs, n=2, axis=1)).mean()
    assert bends["smooth"] < 0.5 * bends["iid"]


def test_same_seed_same_round():
    """A round run twice with one seed gives the same outcome and the same sim time."""
    cfg = CellConfig(scene=SceneConfig(layout="pile", num_objects=3), interactions=2)
    results = []
    for _ in range(2):
        cell = GraspCell(cfg)
        results.append(run_round(cell, RandomPolicy(RandomConfig(pick="depth")), seed=3, index=1))
        cell.close()
    assert results[0] == results[1]
    assert results[0].interactions == 2 and results[0].total_s > 0


@pytest.mark.slow
def test_oracle_meets_the_foundation_goal_on_20_pile_rounds():
    """The acceptance run: 20 pile rounds of test objects, seed 0, GSR >= 0.85, DR >= 0.80."""
    from grasp_mars.rollout.loop import run_round
    from grasp_mars.rollout.metrics import aggregate

    cell = GraspCell(CellConfig())
    results = [run_round(cell, OraclePolicy(), 0, i) for i in range(20)]
    cell.close()
    agg = aggregate(results)
    assert agg["gsr"] >= 0.85 and agg["dr"] >= 0.80, agg


class _OneTarget:
    """The oracle's plan collapsed to one hand target (its grasp point, waypoint 7) repeated
    over the sequence: what a single-step policy (td3bc, dense_td3bc, frameskip_td3bc) sends,
    chosen with every input it could want (the privileged state, the hand, the gripper)."""

    name = "oracle_one_target"

    def __init__(self, every: int | None):
        self.inner = OraclePolicy()
        self.observe_every = every

    def reset(self, rng):
        self.inner.reset(rng)

    def select_sequence(self, obs):
        seq = np.asarray(self.inner.select_sequence(obs))
        return np.repeat(seq[7:8], len(seq), axis=0)


@pytest.mark.parametrize("every", [None, 12])
def test_a_one_target_policy_cannot_grasp_whatever_it_observes(every):
    """Why the single-step baselines score exactly 0: a grasp succeeds when the object rises
    5 cm between the gripper's close (waypoint 7) and its check (waypoint 11) of one sequence,
    and a repeated target does not move the hand in between, under the protocol's fixed
    intervals (None) and dense observation every 12 waypoints (3 s) alike."""
    cfg = CellConfig(scene=SceneConfig(layout="pile", num_objects=2), interactions=2)
    cell = GraspCell(cfg)
    full = [run_round(cell, OraclePolicy(), seed=0, index=i) for i in range(2)]
    one = [run_round(cell, _OneTarget(every), seed=0, index=i) for i in range(2)]
    cell.close()
    assert sum(r.successes for r in full) > 0  # the same plans, executed whole, grasp
    assert sum(r.attempts for r in one) > 0
    assert sum(r.successes for r in one) == 0


def test_the_heightmap_oracle_finds_each_object_as_a_blob():
    """heightmap_oracle (the oracle's rule on the heightmap, no privileged state): on scenes
    of three separate objects, one blob per object, each centred within 1.5 cm of it."""
    from grasp_mars.policies.factory import PolicySpec, make_policy

    policy = make_policy(PolicySpec(type="heightmap_oracle"))
    cell = GraspCell(CellConfig(scene=SceneConfig(num_objects=3)))
    checked = 0
    for seed in range(1, 12):
        cell.reset(np.random.default_rng(seed))
        obs, _ = cell.observe()
        if len(obs.objects) < 3 or _closest_pair_m(obs.objects) < 0.02:
            continue  # touching objects merge into one blob: not this test's scene
        checked += 1
        blobs = policy.blobs(obs)
        centres = [o.vertices_world_m[:, :2].mean(0) for o in obs.objects]
        assert len(blobs) == len(centres) == 3
        for b in blobs:
            c = b.vertices_world_m[:, :2].mean(0)
            assert min(np.linalg.norm(o - c) for o in centres) < 0.015
        assert policy.select_sequence(obs).shape == (16, 5)
        if checked == 2:
            break
    assert checked == 2
    cell.close()


def _closest_pair_m(objects) -> float:
    """The smallest xy gap between any two objects' points."""
    pts = [o.vertices_world_m[:, :2] for o in objects]
    return min(
        float(np.min(np.linalg.norm(a[:, None] - b[None], axis=-1)))
        for i, a in enumerate(pts)
        for b in pts[i + 1 :]
    )
