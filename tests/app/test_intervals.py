"""The report's confidence intervals (telehaptic/results/intervals.py) against published values."""

import math
import statistics

import pytest

from telehaptic.results.cells import aggregate
from telehaptic.results.intervals import mean_half_width, t_quantile, wilson_pct
from telehaptic.results.report import mean_ci, rate_ci

# Student's t, two-sided 95 % (the 0.975 quantile), from the standard tables
T_975 = {1: 12.706, 2: 4.303, 3: 3.182, 4: 2.776, 5: 2.571, 9: 2.262, 10: 2.228, 19: 2.093, 29: 2.045, 30: 2.042}


@pytest.mark.parametrize("dof,table", sorted(T_975.items()))
def test_t_quantile_is_the_table_s(dof, table):
    assert t_quantile(0.975, dof) == pytest.approx(table, abs=0.004)
    assert t_quantile(0.025, dof) == pytest.approx(-t_quantile(0.975, dof), abs=1e-12)


def test_t_tends_to_the_normal():
    assert t_quantile(0.975, 100_000) == pytest.approx(statistics.NormalDist().inv_cdf(0.975), abs=1e-4)


@pytest.mark.parametrize(
    "successes,n,lo,hi",
    # Newcombe (1998), Statistics in Medicine 17, Table I, method 3 (the score interval)
    [(81, 263, 25.53, 36.62), (15, 148, 6.24, 16.05), (0, 20, 0.0, 16.11), (1, 29, 0.61, 17.18)],
)
def test_wilson_is_newcombe_s(successes, n, lo, hi):
    got = wilson_pct(successes, n)
    assert got == pytest.approx((lo, hi), abs=0.006)


def test_wilson_stays_in_range_and_is_not_empty_at_the_ends():
    for n in (1, 2, 10, 1000):
        for k in (0, n):
            lo, hi = wilson_pct(k, n)
            assert 0.0 <= lo < hi <= 100.0
    assert wilson_pct(10, 10)[1] == 100.0 and wilson_pct(0, 10)[0] == pytest.approx(0.0, abs=1e-9)
    for k, n in ((0, 0), (11, 10), (-1, 10)):
        with pytest.raises(ValueError):
            wilson_pct(k, n)


def test_mean_half_width_is_t_times_the_standard_error():
    values = [23.1, 23.4, 22.9, 23.0, 23.6]
    se = statistics.stdev(values) / math.sqrt(5)
    assert mean_half_width(values) == pytest.approx(2.776 * se, rel=2e-3)
    assert mean_half_width([1.0]) is None and mean_half_width([]) is None


def _summary(seed, goal, collided, time_s):
    stream = {"payload_bps": 100.0, "reduction_pct": 50.0}
    return {
        "set": "s", "map": "map2", "algorithm": "prf", "deadband": "none", "noise_m": 0.1, "delay_ms": 0.0,
        "jitter_ms": 0.0, "loss": 0.0, "rate_hz": 20.0, "seed": seed, "reached_goal": goal, "collided": collided,
        "time_s": time_s, "feedback": stream, "transparency_rmse_n": 0.1,
        "energy": {"forward_min_j": 0.0, "backward_min_j": 0.0},
    }  # fmt: skip


def test_a_cell_carries_its_intervals_and_the_report_prints_them():
    runs = [_summary(i, i < 5, i >= 8, 30.0 + i) for i in range(10)]  # 5 goals, 2 collisions in 10
    (cell,) = aggregate(runs).values()
    assert cell.goals == 50.0 and cell.goals_ci == pytest.approx(wilson_pct(5, 10))
    assert cell.collisions_ci == pytest.approx(wilson_pct(2, 10))
    assert cell.time == 32.0 and cell.time_half == pytest.approx(mean_half_width([30.0, 31.0, 32.0, 33.0, 34.0]))
    assert rate_ci(cell.goals, cell.goals_ci) == "50 (24–76)"
    assert mean_ci(cell.time, cell.time_half) == "32.00 ± 1.96"
    assert mean_ci(None, None) == "—" and mean_ci(31.0, None) == "31.00"
