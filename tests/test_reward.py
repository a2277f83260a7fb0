import numpy as np
import pytest

from grasp_mars.reward import RewardConfig, frame_rewards


def test_straight_path_costs_nothing_and_zigzag_costs_its_second_difference():
    line = np.linspace([0, 0, 0], [1, 0.5, -0.5], 16)
    assert np.allclose(frame_rewards(line, None, 0, 0), 0.0)
    zig = np.zeros((4, 3))
    zig[1, 0] = 0.2  # 0, 0.2, 0, 0 in x: second differences -0.4 (at 2) and 0.2 (at 3)
    r = frame_rewards(zig, None, 0, 0, RewardConfig(smooth=0.1))
    assert r[:2] == pytest.approx([0.0, 0.0])
    assert r[2:] == pytest.approx([-0.04, -0.02])


def test_grasp_place_and_lost_terms_land_on_their_frames():
    a = np.zeros((16, 3))
    r = frame_rewards(a, success_at=11, placed=2, lost=1, config=RewardConfig())
    assert r[11] == pytest.approx(1.0)
    assert r[-1] == pytest.approx(2 * 1.0 - 0.5)
    assert r.sum() == pytest.approx(1.0 + 2.0 - 0.5)
    assert np.count_nonzero(r) == 2


def test_an_interrupted_sequence_sums_only_what_it_executed():
    assert frame_rewards(np.zeros((3, 3)), None, 0, 0).shape == (3,)
    assert frame_rewards(np.zeros((0, 3)), None, 0, 0).shape == (0,)
