import math

import pytest

from telehaptic.common.operator import PdState, hand_force, pd_autopilot, wheel_step


def test_pd_eq_4_2_hand_values(cfg):
    op = cfg.operator                                    # Kp = 3, Kd = 0.2 (eq. 4-3)
    w, s = pd_autopilot(PdState(), 0.5, 0.0, 0.05, op)
    assert w == pytest.approx(1.5)                       # no derivative kick on the first step
    w, s = pd_autopilot(s, 0.5, 0.1, 0.05, op)           # e = 0.4, de/dt = -2
    assert w == pytest.approx(3 * 0.4 + 0.2 * -2.0)


def test_pd_wraps_the_heading_error(cfg):
    w, s = pd_autopilot(PdState(), math.radians(170), math.radians(-170), 0.05, cfg.operator)
    assert w == pytest.approx(3 * math.radians(-20))     # the short way round
    w, _ = pd_autopilot(s, math.radians(-175), math.radians(170), 0.05, cfg.operator)
    # e goes from -20 deg to +15 deg: derivative is +35 deg / 0.05 s, not -325 deg
    assert w == pytest.approx(3 * math.radians(15) + 0.2 * math.radians(35) / 0.05)


def test_wheel_is_a_1kg_mass(cfg):
    assert cfg.wheel.mass_kg == 1.0
    assert wheel_step(0.0, 2.0, 0.5, 0.1, cfg.wheel) == pytest.approx(0.15)   # a = 1.5 m/s^2
    assert hand_force(0.6, 0.1, cfg.wheel) == pytest.approx(cfg.wheel.hand_gain_nspm * 0.5)


def test_hand_and_feedback_settle_at_reduced_speed(cfg):
    v = 0.0
    for _ in range(2000):
        v = wheel_step(v, hand_force(0.6, v, cfg.wheel), 0.4, 0.01, cfg.wheel)
    assert v == pytest.approx(0.6 - 0.4 / cfg.wheel.hand_gain_nspm)
