"""The heading predictor (operator.heading "predicted"): the turn the commands already sent
will make, over phi_dot = omega (eq. 4-2)."""

import pytest
from hypothesis import given
from hypothesis import strategies as st

from telehaptic.master.predictor import MAX_RUNS, TurnLog

DT = 0.05


def _log(omegas, first_tick=0):
    log = TurnLog()
    for i, w in enumerate(omegas):
        log = log.sent(first_tick + i, w)
    return log


@given(
    omegas=st.lists(st.sampled_from([-1.0, 0.0, 0.5, 2.0]), min_size=1, max_size=60),
    data=st.data(),
)
def test_the_turn_is_the_sum_of_the_commands_after_the_pose(omegas, data):
    """Kept as runs of equal omega, the turn of ticks in (cmd_tick, now) is the plain sum."""
    now = len(omegas)
    cmd_tick = data.draw(st.integers(-1, now))
    log = _log(omegas)
    expected = sum(w * DT for i, w in enumerate(omegas) if cmd_tick < i < now)
    assert log.turn_after(cmd_tick, now, DT) == pytest.approx(expected, abs=1e-12)
    # what the pose has integrated can be forgotten without changing any later answer
    kept = log.forget_until(cmd_tick)
    for later in range(cmd_tick, now + 1):
        assert kept.turn_after(later, now, DT) == pytest.approx(log.turn_after(later, now, DT), abs=1e-12)


def test_a_held_omega_is_one_run_and_the_log_is_bounded():
    assert len(_log([0.3] * 500).runs) == 1
    alternating = _log([(-1.0) ** i for i in range(3 * MAX_RUNS)])
    assert len(alternating.runs) == MAX_RUNS and alternating.runs[-1][0] == 3 * MAX_RUNS - 1


def test_the_last_run_lasts_until_now():
    log = _log([1.0, 1.0, 2.0])  # runs (0, 1.0), (2, 2.0)
    assert log.turn_after(0, 10, DT) == pytest.approx((1.0 + 2.0 * 8) * DT)
    assert log.turn_after(-1, 2, DT) == pytest.approx(2 * 1.0 * DT)


def test_the_believed_position_follows_the_arcs_of_the_commands_sent():
    """pose_after: straight on at 0.5 m/s for 1 s, then a quarter turn (pi/2 rad/s for 1 s):
    the unicycle's arcs, from the reported pose; ticks at or before cmd_tick are in the pose."""
    import math

    dt, v = 0.05, 0.5
    log = TurnLog().sent(0, 0.0).sent(20, math.pi / 2)
    x, y, phi = log.pose_after(-1, 40, dt, (1.0, 2.0, 0.0), v)
    r = v / (math.pi / 2)  # the arc's radius
    assert (x, y, phi) == pytest.approx((1.0 + 0.5 + r, 2.0 + r, math.pi / 2))
    # the first half second is already in the reported pose: only what follows is added
    x, y, _ = log.pose_after(9, 20, dt, (0.0, 0.0, 0.0), v)
    assert (x, y) == pytest.approx((0.5 * 10 * dt, 0.0))
    assert log.pose_after(40, 40, dt, (3.0, 4.0, 1.0), v) == (3.0, 4.0, 1.0)  # nothing sent since
