import numpy as np

from grasp_mars.constants import WORKSPACE_ORIGIN_WORLD_M, WORKSPACE_SIZE_M
from grasp_mars.control.action_space import normalised_to_world, world_to_normalised
from grasp_mars.control.kinematics import R_WORLD_LINK6_TOPDOWN
from grasp_mars.sim.robot import OBSERVE_Q_RAD


def workspace_grid(n=4):
    axes = [np.linspace(o, o + WORKSPACE_SIZE_M, n) for o in WORKSPACE_ORIGIN_WORLD_M]
    return np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, 3)


def test_fk_of_ik_within_1mm_over_the_workspace(kin):
    """FK(IK(x)) lands within 1 mm of x, top-down, at every point of a 4x4x4 workspace grid."""
    targets = workspace_grid()
    res = kin.ik(targets, OBSERVE_Q_RAD)
    pos, rot = kin.fk(res.q_rad)
    assert np.linalg.norm(pos - targets, axis=1).max() < 1e-3
    assert np.abs(rot - R_WORLD_LINK6_TOPDOWN).max() < 1e-2
    assert res.converged.all()


def test_ik_respects_joint_limits(kin):
    """Every IK solution lies inside the URDF joint limits."""
    res = kin.ik(workspace_grid(3), OBSERVE_Q_RAD)
    assert np.all(res.q_rad >= kin.q_low_rad - 1e-9)
    assert np.all(res.q_rad <= kin.q_high_rad + 1e-9)


def test_unreachable_target_reports_a_residual(kin):
    """A target 2 m away cannot be reached: the residual says so."""
    res = kin.ik(np.array([[2.0, 0.0, 0.2]]), OBSERVE_Q_RAD)
    assert res.pos_err_m[0] > 0.5
    assert not res.converged[0]


def test_observe_pose_tcp_is_over_the_box(kin):
    """The observe pose puts the TCP over the target box at 0.20 m."""
    pos, _ = kin.fk(OBSERVE_Q_RAD)
    assert np.allclose(pos[0], [0.45, -0.36, 0.20], atol=2e-3)


def test_action_space_round_trip_and_corners():
    """[-1, 1]^3 maps onto the action volume and back exactly."""
    a = np.array([[-1, -1, -1], [1, 1, 1], [0, 0, 0]], dtype=np.float64)
    w = normalised_to_world(a)
    assert np.allclose(w[0], [0.30, -0.45, 0.0])
    assert np.allclose(w[1], [0.60, 0.15, 0.30])
    assert np.allclose(world_to_normalised(w), a)
