import numpy as np

from grasp_mars.control.trajectory import JointLimits, TrajectoryPlanner
from grasp_mars.sim.robot import OBSERVE_Q_RAD

DT = 1.0 / 1000.0


def smooth_path(kin):
    """IK waypoints along an arc over the workspace."""
    s = np.linspace(0, 1, 8)
    pts = np.stack([0.35 + 0.2 * s, 0.1 * np.sin(3 * s), 0.15 + 0.05 * s], 1)
    return kin.ik(pts, OBSERVE_Q_RAD).q_rad


def test_trajectory_within_limits(kin):
    """Sampled velocity, acceleration and jerk stay within the limits."""
    limits = JointLimits()
    path = TrajectoryPlanner(6, limits).plan(OBSERVE_Q_RAD, smooth_path(kin))
    _, pos, vel, acc = path.sample(DT)
    assert np.abs(vel).max() <= limits.max_velocity_rad_s * (1 + 1e-6)
    assert np.abs(acc).max() <= limits.max_acceleration_rad_s2 * (1 + 1e-6)
    jerk = np.diff(acc, axis=0) / DT
    assert np.abs(jerk).max() <= limits.max_jerk_rad_s3 * 1.05


def test_trajectory_passes_through_every_waypoint_without_stopping(kin):
    """Each segment ends on its waypoint; the arm is moving at inner waypoints, at rest at the
    last and at flagged stops."""
    wps = smooth_path(kin)
    stop = np.zeros(len(wps), dtype=bool)
    stop[3] = True
    path = TrajectoryPlanner(6).plan(OBSERVE_Q_RAD, wps, stop=stop)
    speeds = []
    for i, seg in enumerate(path.segments):
        q, v, _ = (np.asarray(x) for x in seg.at_time(seg.duration))
        assert np.allclose(q, wps[i], atol=1e-6)
        speeds.append(np.linalg.norm(v))
    speeds = np.asarray(speeds)
    inner = [i for i in range(len(wps) - 1) if not stop[i]]
    assert np.all(speeds[inner] > 0.05)
    assert speeds[3] < 1e-9 and speeds[-1] < 1e-9


def test_via_velocities_are_faster_than_stopping(kin):
    """Passing through waypoints takes less time than stopping at each."""
    wps = smooth_path(kin)
    planner = TrajectoryPlanner(6)
    through = planner.plan(OBSERVE_Q_RAD, wps).duration_s
    stopping = planner.plan(OBSERVE_Q_RAD, wps, stop=np.ones(len(wps), dtype=bool)).duration_s
    assert through < 0.9 * stopping


def test_repeated_waypoints_plan_as_holds():
    """A single-step policy repeats one target over the sequence: after the first segment the
    arm is at rest on the waypoint, and ruckig's refusal of a zero-length segment must not
    break the plan."""
    import numpy as np

    from grasp_mars.control.trajectory import TrajectoryPlanner

    planner = TrajectoryPlanner(6)
    q0 = np.zeros(6)
    target = np.full(6, 0.3)
    path = planner.plan(q0, np.repeat(target[None], 16, axis=0), stop=np.zeros(16, bool))
    assert len(path.segments) == 16
    assert np.allclose(path.at_time(path.duration_s)[0], target, atol=1e-6)
    assert path.segment_end_s[1] - path.segment_end_s[0] < 1e-6  # the repeats take no time
    pos, vel = path.sample_segment(5, 1 / 240)
    assert np.allclose(pos, target, atol=1e-6) and np.allclose(vel, 0.0)
