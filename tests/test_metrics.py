import pytest

from grasp_mars.rollout.metrics import (
    RoundResult,
    aggregate,
    declutter_rate,
    grasp_success_rate,
    motion_smooth_ratio,
)


def rounds():
    return [
        RoundResult(
            seed=0,
            index=0,
            objects=6,
            attempts=6,
            successes=5,
            removed=5,
            lost=0,
            interactions=6,
            motion_s=30.0,
            total_s=40.0,
        ),
        RoundResult(
            seed=0,
            index=1,
            objects=5,
            attempts=4,
            successes=1,
            removed=1,
            lost=1,
            interactions=6,
            motion_s=10.0,
            total_s=40.0,
        ),
    ]


def test_gsr_is_pooled_over_attempts():
    """GSR = all successes / all attempts (6/10), not a mean of per-round rates."""
    assert grasp_success_rate(rounds()) == pytest.approx(0.6)


def test_dr_is_the_mean_of_per_round_rates():
    """DR = mean(5/6, 1/5)."""
    assert declutter_rate(rounds()) == pytest.approx((5 / 6 + 1 / 5) / 2)


def test_msr_is_the_mean_of_motion_over_total():
    """MSR = mean(30/40, 10/40)."""
    assert motion_smooth_ratio(rounds()) == pytest.approx(0.5)


def test_aggregate_counts_and_empty_input():
    agg = aggregate(rounds())
    assert (agg["attempts"], agg["successes"], agg["removed"], agg["lost"]) == (10, 6, 6, 1)
    assert aggregate([])["gsr"] == 0.0


# ---- shaking, jerk, time per object (hand-built timelines) ---------------------------------
def _line(points):
    import numpy as np

    return np.asarray(points, dtype=float)


def test_shaking_counts_back_and_forth_but_not_the_grasp_stop():
    import numpy as np

    from grasp_mars.rollout.metrics import shaking_time_s

    seg = np.full(16, 0.5)
    # a straight run: nothing reverses
    straight = _line([[0.3 + 0.01 * i, 0, 0.1] for i in range(16)])
    assert shaking_time_s(straight, np.ones(16, bool), seg) == 0.0
    # zig-zag in x: every segment after the first reverses (14 of them), except into
    # waypoint 8 (waypoint 7 is the grasp stop) and into 16 (does not exist)
    zig = _line([[0.3 + 0.02 * (i % 2), 0, 0.1] for i in range(16)])
    assert shaking_time_s(zig, np.ones(16, bool), seg) == pytest.approx(0.5 * 13)
    # down to grasp at 7, then up: the stop at 7 is not shaking
    down_up = _line(
        [[0.4, 0, 0.2 - 0.02 * i] for i in range(8)] + [[0.4, 0, 0.06 + 0.02 * i] for i in range(8)]
    )
    assert shaking_time_s(down_up, np.ones(16, bool), seg) == 0.0
    # tiny jitter under 5 mm is not shaking either
    jitter = _line([[0.3 + 0.001 * (i % 2), 0, 0.1] for i in range(16)])
    assert shaking_time_s(jitter, np.ones(16, bool), seg) == 0.0
    # masked waypoints are skipped: only executed ones form segments
    valid = np.zeros(16, bool)
    valid[:3] = True
    assert shaking_time_s(zig, valid, seg) == pytest.approx(0.5)
    # up, then sideways with 2 mm back: a corner, not a reversal; 1 cm back is one
    for back, shaking in ((0.002, 0.0), (0.01, 0.5)):
        corner = _line([[0.4, 0, 0.1], [0.4, 0, 0.2], [0.4, 0.1, 0.2 - back]] + [[0.4, 0.1, 0.1]])
        assert shaking_time_s(corner, np.ones(4, bool), seg[:4]) == pytest.approx(shaking)


def test_msr_subtracts_shaking_and_jerk_has_a_known_answer():
    import numpy as np

    from grasp_mars.rollout.metrics import RoundResult, aggregate, jerk_stats

    r = RoundResult(0, 0, 6, 6, 3, 3, 0, 6, motion_s=20.0, total_s=40.0, shaking_s=4.0)
    assert r.msr == pytest.approx(16.0 / 40.0)
    t = np.linspace(0, 1, 31)
    p = np.stack([t**3, np.zeros_like(t), np.zeros_like(t)], 1)  # x = t^3: jerk 6 m/s^3
    js, n = jerk_stats(t, p)
    assert n == 28 and js / n == pytest.approx(6.0, rel=1e-6)
    assert jerk_stats(t[:3], p[:3]) == (0.0, 0)
    r2 = RoundResult(
        0, 1, 6, 6, 6, 6, 0, 6, motion_s=30.0, total_s=36.0, jerk_sum=js, jerk_samples=n
    )
    agg = aggregate([r, r2])
    assert agg["time_per_object_s"] == pytest.approx((40.0 + 36.0) / 9)
    assert agg["mean_jerk_m_s3"] == pytest.approx(6.0)
    assert agg["per_round_spread"]["gsr"]["min"] == pytest.approx(0.5)
    assert agg["per_round_spread"]["msr"]["max"] == pytest.approx(30 / 36)
