import pytest

from grasp_mars.evaluation.metrics import (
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
