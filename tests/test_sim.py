import numpy as np
import pytest

from grasp_mars.cell import CellConfig, GraspCell
from grasp_mars.geometry import CameraConfig
from grasp_mars.policies.scripted import OraclePolicy
from grasp_mars.sim.camera import Camera
from grasp_mars.sim.scene import SceneConfig, build_scene, load_object_set
from grasp_mars.sim.world import World


def test_depth_of_the_table_plane_matches_geometry():
    """Depth of the empty table equals the ray-plane distance within 2 mm at every pixel."""
    world = World()
    col = world.p.createCollisionShape(world.p.GEOM_BOX, halfExtents=[1, 1, 0.01])
    vis = world.p.createVisualShape(world.p.GEOM_BOX, halfExtents=[1, 1, 0.01])
    world.p.createMultiBody(0, col, vis, basePosition=[0, 0, -0.01])
    cam = Camera(world, CameraConfig(width=64, height=64))
    depth = cam.render_depth()
    assert depth.shape == (64, 64) and depth.dtype == np.float32
    from grasp_mars.geometry import pixel_rays_world

    rays = pixel_rays_world(cam.intrinsics, cam.T_world_cam, 64, 64)
    expected = -cam.eye_world_m[2] / rays[..., 2]  # z = 0 plane
    hits = (rays[..., 2] < 0) & (expected < 1.9)  # the table, closer than the far plane
    assert np.abs(depth[hits] - expected[hits]).max() < 2e-3
    pts = cam.depth_to_points_world(depth)
    assert np.abs(pts[hits][:, 2]).max() < 2e-3
    world.close()


def test_camera_geometry_is_r_2l_theta_pi_over_3():
    world = World()
    cam = Camera(world)
    d = cam.eye_world_m - cam.target_world_m
    assert np.linalg.norm(d) == pytest.approx(0.60)
    assert np.arccos(d[2] / np.linalg.norm(d)) == pytest.approx(np.pi / 3)
    assert cam.intrinsics[0, 0] == pytest.approx(32 / np.tan(np.deg2rad(22.5)))
    world.close()


@pytest.mark.parametrize("layout", ["pile", "packed"])
def test_same_seed_same_scene(layout):
    """Two scenes built from the same seed have identical objects and poses."""
    objects = load_object_set("test")
    poses = []
    for _ in range(2):
        world = World()
        scene = build_scene(world, SceneConfig(layout=layout), objects, np.random.default_rng(7))
        poses.append(scene.environment_state())
        world.close()
    assert len(poses[0]["position_m"]) >= 4
    assert np.array_equal(poses[0]["position_m"], poses[1]["position_m"])
    assert np.array_equal(poses[0]["quaternion_xyzw"], poses[1]["quaternion_xyzw"])


def test_mixed_layout_draws_pile_or_packed_per_round():
    """mixed: a round is packed with probability packed_fraction, built exactly as that layout
    would be from the rest of its generator's stream."""
    objects = load_object_set("test")
    world = World()

    def build(cfg, seed):
        world.reset()
        rng = np.random.default_rng(seed)
        scene = build_scene(world, cfg, objects, rng)
        return scene.layout, scene.environment_state()["position_m"], rng

    got = [build(SceneConfig(layout="mixed", num_objects=2), s)[0] for s in range(8)]
    assert set(got) == {"pile", "packed"}
    for seed, layout in enumerate(got[:3]):
        rng = np.random.default_rng(seed)
        rng.random()  # the mixed layout's draw
        world.reset()
        want = build_scene(world, SceneConfig(layout=layout, num_objects=2), objects, rng)
        again = build(SceneConfig(layout="mixed", num_objects=2), seed)[1]
        assert np.array_equal(want.environment_state()["position_m"], again)
    assert build(SceneConfig(layout="mixed", packed_fraction=1.0, num_objects=2), 0)[0] == "packed"
    assert build(SceneConfig(layout="mixed", packed_fraction=0.0, num_objects=2), 0)[0] == "pile"
    world.close()
    with pytest.raises(ValueError, match="packed_fraction"):
        SceneConfig(layout="mixed", packed_fraction=1.5).validate()


def test_packed_objects_are_placed_apart_and_sit_in_the_workspace(monkeypatch):
    """Packed objects are placed without contact; after settling they are all in the
    workspace. (Settling may topple an object that its URDF stands on an unstable face, as
    random_050 does onto bar_00 here: placing objects in a stable rest pose is to come.)"""
    from grasp_mars.sim import scene as scene_module

    settle = scene_module.Scene.settle
    monkeypatch.setattr(scene_module.Scene, "settle", lambda self, max_s=2.0: None)
    world = World()
    scene = build_scene(
        world, SceneConfig(layout="packed"), load_object_set("test"), np.random.default_rng(3)
    )
    world.p.performCollisionDetection()
    bodies = list(scene.objects)
    assert len(bodies) == 6
    for i, a in enumerate(bodies):
        for b in bodies[i + 1 :]:
            assert not world.p.getContactPoints(a, b)
    settle(scene, 2.0)
    assert all(scene.in_workspace(a) for a in bodies)
    world.close()


def test_object_sets_split_and_globs(tmp_path):
    """train, test and the unseen family are disjoint; the unseen family is every L shape and
    no L is anywhere else; the elongated families a wrist needs are in train and test; a glob
    that matches nothing is a clear error."""
    train = {o.name for o in load_object_set("train")}
    test = {o.name for o in load_object_set("test")}
    unseen = {o.name for o in load_object_set("unseen")}
    assert train and test and not train & test and not unseen & (train | test)
    assert unseen == {f"ell_{k:02d}" for k in range(10)}
    for family in ("bar", "slab", "stick"):
        assert {f"{family}_00", f"{family}_05"} <= test and f"{family}_01" in train
    with pytest.raises(ValueError, match="matches no URDF"):
        load_object_set(str(tmp_path / "*.urdf"))
    boxes = load_object_set("sim_assets/primitives/box_0*.urdf")
    assert [o.name for o in boxes][:2] == ["box_00", "box_01"]


def test_bad_layout_is_refused():
    with pytest.raises(ValueError, match="layout"):
        SceneConfig(layout="heap").validate()


def test_oracle_grasps_a_lone_cube():
    """One cube on the table: the oracle's sequence lifts it, carries it and drops it in the box."""
    cfg = CellConfig(
        scene=SceneConfig(
            layout="packed", objects="sim_assets/primitives/box_01.urdf", num_objects=1
        )
    )
    cell = GraspCell(cfg)
    cell.reset(np.random.default_rng(0))
    policy = OraclePolicy()
    policy.reset(np.random.default_rng(0))
    obs, observe_s = cell.observe()
    assert len(obs.objects) == 1
    res = cell.execute(policy.select_sequence(obs), observe_s=observe_s)
    assert res.attempted and res.success and res.grasped == "box_01"
    assert res.removed == ["box_01"] and res.objects_left == 0
    assert res.record.ik_residual_m.max() < 1e-3
    cell.close()


def test_a_physics_client_prints_nothing_into_the_progress_bars(capfd):
    """PyBullet's C code prints argv[0]= on connect; World silences it (fd 1 and 2)."""
    import ctypes

    from grasp_mars.sim.world import World

    capfd.readouterr()
    World()
    ctypes.CDLL(None).fflush(None)  # C's buffered output, as at exit
    out, err = capfd.readouterr()
    assert out == "" and err == ""


def test_an_l_shape_collides_and_reads_as_its_two_parts():
    """An L is two convex parts: a point in its notch is outside the collision shape (PyBullet
    collides each part's hull) and outside the grasp geometry's points (each part's own hull,
    not the hull of the whole, which would fill the notch)."""
    from grasp_mars.sim.scene import _load_object, collision_parts

    spec = next(o for o in load_object_set("unseen") if o.name == "ell_00")
    parts = collision_parts(spec.urdf_path, spec.scale)
    assert parts is not None and len(parts) == 2
    world = World()
    try:
        obj = _load_object(world, spec, [0.0, 0.0, 0.5], [0, 0, 0, 1])
        lo = np.minimum(parts[0].min(0), parts[1].min(0))
        hi = np.maximum(parts[0].max(0), parts[1].max(0))
        notch = np.array([hi[0] - 0.01, hi[1] - 0.01, 0.0])  # far corner of the bounding box
        assert np.linalg.norm(obj.vertices_body_m[:, :2] - notch[:2], axis=1).min() > 0.01
        p = world.p
        ball = p.createMultiBody(
            0.01,
            p.createCollisionShape(p.GEOM_SPHERE, radius=0.004),
            basePosition=notch + [0, 0, 0.5],
        )
        assert min(c[8] for c in p.getClosestPoints(obj.body, ball, 0.2)) > 0.005
        assert np.all(lo < notch) and np.all(notch[:2] < hi[:2])
    finally:
        world.close()
