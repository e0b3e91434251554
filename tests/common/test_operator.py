import math

import pytest

from telehaptic.common.operator import PdState, hand_force, pd_autopilot, wheel_step


def test_pd_eq_4_2_hand_values(cfg):
    op = cfg.operator  # Kp = 3, Kd = 0.2 (eq. 4-3)
    w, s = pd_autopilot(PdState(), 0.5, 0.0, 0.05, op)
    assert w == pytest.approx(1.5)  # no derivative on the first step
    w, s = pd_autopilot(s, 0.5, 0.1, 0.05, op)  # e = 0.4, de/dt = -2
    assert w == pytest.approx(3 * 0.4 + 0.2 * -2.0)


def test_pd_has_no_derivative_kick_when_gamma_jumps(cfg):
    _, s = pd_autopilot(PdState(), 0.0, 0.0, 0.05, cfg.operator)
    w, _ = pd_autopilot(s, 1.0, 0.0, 0.05, cfg.operator)
    assert w == pytest.approx(3.0)  # Kp * 1, no Kd * 1 / 0.05


def test_pd_wraps_the_heading_error(cfg):
    w, s = pd_autopilot(PdState(), math.radians(170), math.radians(-170), 0.05, cfg.operator)
    assert w == pytest.approx(3 * math.radians(-20))  # the short way round
    w, _ = pd_autopilot(s, math.radians(170), math.radians(175), 0.05, cfg.operator)
    # phi_hat crossed +-180 by -15 deg: de/dt = +15 deg / 0.05 s, not -345 deg
    assert w == pytest.approx(3 * math.radians(-5) + 0.2 * math.radians(15) / 0.05)


def test_wheel_is_a_1kg_mass(cfg):
    assert cfg.wheel.mass_kg == 1.0
    # b = 0: a free 1-kg mass, F_h = 2 N, v_m = 0 -> a = 2 m/s^2
    assert wheel_step(0.0, 2.0, 0.0, 0.0, 0.1, cfg.wheel) == pytest.approx(0.2)
    assert hand_force(0.6, 0.1, cfg.wheel) == pytest.approx(cfg.wheel.hand_gain_nspm * 0.5)


def test_wheel_step_is_backward_euler_in_the_port_force(cfg):
    b, dt, v0, fh, vm = 10.0, 0.05, 0.3, 1.0, 0.8
    v1 = wheel_step(v0, fh, vm, b, dt, cfg.wheel)
    f_m = b * v1 - math.sqrt(2 * b) * vm  # eq. 3-7 at the new velocity
    assert cfg.wheel.mass_kg * (v1 - v0) / dt == pytest.approx(fh - f_m)


def test_wheel_settles_where_hand_and_port_force_balance(cfg):
    """With the wave returning v_m for a feedback force F: F_m -> F and xdot -> v_ref - F/k."""
    b, force = 10.0, 0.4
    v = 0.0
    for _ in range(3000):
        v_m = (b * v - force) / math.sqrt(2 * b)  # a matched slave feeling F
        v = wheel_step(v, hand_force(0.6, v, cfg.wheel), v_m, b, 0.01, cfg.wheel)
    assert v == pytest.approx(0.6 - force / cfg.wheel.hand_gain_nspm)
