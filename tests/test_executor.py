import numpy as np
import pytest

from grasp_mars.control.action_space import world_to_normalised
from grasp_mars.control.executor import Executor, ExecutorConfig
from grasp_mars.policies.scripted import grasp_sequence_world


def a_sequence(fake_arm):
    pick = np.array([0.42, 0.03, 0.02])
    return world_to_normalised(grasp_sequence_world(fake_arm.tcp_position_world(), pick)).astype(
        np.float32
    )


def test_executor_reaches_every_waypoint(fake_arm):
    """With a perfect arm the hand reaches each commanded waypoint within 1 mm, top-down."""
    ex = Executor(fake_arm, kinematics=fake_arm.kin)
    rec = ex.execute(a_sequence(fake_arm))
    err = np.linalg.norm(rec.reached_world_m - rec.commanded_world_m, axis=1)
    assert err.max() < 1e-3
    assert not rec.clipped.any() and not rec.unreachable.any()
    assert np.all(np.diff(rec.sim_time_s) >= 0)
    assert rec.motion_s > 0 and rec.end_time_s > rec.start_time_s


def test_gripper_schedule_closes_after_7_and_opens_after_15(fake_arm):
    """The default schedule: open through waypoint 6, closed 7-14, open at 15."""
    rec = Executor(fake_arm, kinematics=fake_arm.kin).execute(a_sequence(fake_arm))
    assert not rec.gripper_closed[:7].any()
    assert rec.gripper_closed[7:15].all()
    assert not rec.gripper_closed[15]


def test_out_of_range_targets_are_clipped_and_flagged(fake_arm):
    """A target outside [-1, 1]^3 is clipped into the action volume and flagged."""
    seq = a_sequence(fake_arm)
    seq[2] = [1.5, 0.0, 0.0]
    rec = Executor(fake_arm, kinematics=fake_arm.kin).execute(seq)
    assert rec.clipped[2] and rec.clipped.sum() == 1
    assert rec.commanded_world_m[2, 0] == pytest.approx(0.60)


def test_masked_waypoints_hold_still(fake_arm):
    """Only the first waypoint is valid: the arm goes there and holds for the other 15."""
    cfg = ExecutorConfig(hold_s_per_waypoint=0.1)
    ex = Executor(fake_arm, cfg, kinematics=fake_arm.kin)
    mask = np.zeros(16, dtype=bool)
    mask[0] = True
    rec = ex.execute(a_sequence(fake_arm), mask)
    assert np.allclose(rec.reached_world_m[1:], rec.reached_world_m[0], atol=1e-9)
    assert rec.sim_time_s[-1] - rec.sim_time_s[0] == pytest.approx(15 * 0.1, abs=0.01)


@pytest.mark.parametrize(
    "bad, message",
    [
        (np.full((16, 3), np.nan, dtype=np.float32), "NaN"),
        (np.zeros((15, 3), dtype=np.float32), "shape"),
        (np.zeros((16, 3), dtype=np.int64), "dtype"),
        ([[0.0, 0.0, 0.0]] * 16, "numpy array"),
    ],
)
def test_bad_sequences_raise_clear_errors(fake_arm, bad, message):
    with pytest.raises(ValueError, match=message):
        Executor(fake_arm, kinematics=fake_arm.kin).execute(bad)


def test_bad_mask_raises(fake_arm):
    with pytest.raises(ValueError, match="mask"):
        Executor(fake_arm, kinematics=fake_arm.kin).execute(
            a_sequence(fake_arm), np.ones(16, dtype=np.int64)
        )
