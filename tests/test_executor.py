import numpy as np
import pytest
from conftest import FakeArm

from grasp_mars.constants import GRIPPER_CLOSE, GRIPPER_OPEN
from grasp_mars.control.action_space import with_schedule, world_to_normalised
from grasp_mars.control.executor import Executor, ExecutorConfig
from grasp_mars.policies.scripted import grasp_sequence_world


def a_sequence(fake_arm):
    pick = np.array([0.42, 0.03, 0.02])
    hand = world_to_normalised(grasp_sequence_world(fake_arm.tcp_position_world(), pick))
    return with_schedule(hand.astype(np.float32), 0.0)


def test_executor_reaches_every_waypoint(fake_arm):
    """With a perfect arm the hand reaches each commanded waypoint within 1 mm, top-down."""
    ex = Executor(fake_arm, kinematics=fake_arm.kin)
    rec = ex.execute(a_sequence(fake_arm))
    err = np.linalg.norm(rec.reached_world_m - rec.commanded_world_m, axis=1)
    assert err.max() < 1e-3
    assert not rec.clipped.any() and not rec.unreachable.any()
    assert np.all(np.diff(rec.sim_time_s) >= 0)
    assert rec.motion_s > 0 and rec.end_time_s > rec.start_time_s


def test_the_4_phase_commands_close_at_7_and_open_at_15(fake_arm):
    """The 4-phase sequence's commands: open through waypoint 6, closed 7-14, open at 15; the
    arm stops (and holds for the fingers) exactly where the command changes."""
    rec = Executor(fake_arm, kinematics=fake_arm.kin).execute(a_sequence(fake_arm))
    assert not rec.gripper_closed[:7].any()
    assert rec.gripper_closed[7:15].all()
    assert not rec.gripper_closed[15]
    assert np.flatnonzero(rec.gripper_stop).tolist() == [7, 15]


def test_the_gripper_acts_where_its_command_changes_at_any_index(fake_arm):
    """Closed from waypoint 0 (a hand already over its object closes at once), open from 3; the
    state carries over to the next sequence, whose first waypoint opens (no change: no stop)."""
    ex = Executor(fake_arm, kinematics=fake_arm.kin)
    seq = a_sequence(fake_arm)
    seq[:, -1] = GRIPPER_OPEN
    seq[:3, -1] = GRIPPER_CLOSE
    rec = ex.execute(seq)
    assert rec.gripper_closed[:3].all() and not rec.gripper_closed[3:].any()
    assert np.flatnonzero(rec.gripper_stop).tolist() == [0, 3]
    seq[:, -1] = GRIPPER_CLOSE
    rec = ex.execute(seq)
    assert rec.gripper_closed.all() and ex.closed and fake_arm.closed
    assert np.flatnonzero(rec.gripper_stop).tolist() == [0]
    rec = ex.execute(seq)  # already closed: nothing changes, the arm never stops
    assert not rec.gripper_stop.any() and rec.gripper_closed.all()


def test_a_cut_sequence_hands_its_motion_to_the_next_one(fake_arm, kin):
    """Cut after waypoint 4 mid-motion, the arm passes it at speed and the replacement (the rest
    of the same path) is planned from that motion: the commanded joint velocity changes by no
    more than the acceleration limit allows in one step. Planned from rest, the commanded
    velocity drops to about zero in one step."""
    seq = a_sequence(fake_arm)
    replacement = np.concatenate([seq[5:], np.repeat(seq[-1:], 5, axis=0)])
    a_step = ExecutorConfig().limits.max_acceleration_rad_s2 * fake_arm.dt_s

    def speed_jump(arm, forget: bool) -> tuple[float, float]:
        ex = Executor(arm, kinematics=kin)
        ex.execute(seq, hold_masked=False, cut=5)
        n = len(arm.commands)
        if forget:
            ex.reset()
        ex.execute(replacement, hold_masked=False)
        before, after = arm.velocities[n - 1], arm.velocities[n]
        return float(np.abs(before).max()), float(np.abs(after - before).max())

    speed, jump = speed_jump(fake_arm, forget=False)
    assert speed > 0.2  # still moving at the cut
    assert jump <= 1.05 * a_step
    _, jump_from_rest = speed_jump(FakeArm(kin), forget=True)
    assert jump_from_rest > 3 * a_step


def test_out_of_range_targets_are_clipped_and_flagged(fake_arm):
    """A target outside [-1, 1]^3 is clipped into the action volume and flagged."""
    seq = a_sequence(fake_arm)
    seq[2, :3] = [1.5, 0.0, 0.0]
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
        (np.full((16, 5), np.nan, dtype=np.float32), "NaN"),
        (np.zeros((15, 5), dtype=np.float32), "shape"),
        (np.zeros((16, 4), dtype=np.float32), r"\(16, 5\) \(x, y, z, yaw, gripper"),
        (np.zeros((16, 5), dtype=np.int64), "dtype"),
        ([[0.0, 0.0, 0.0, 0.0]] * 16, "numpy array"),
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
