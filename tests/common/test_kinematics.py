import math

import pytest

from telehaptic.common.kinematics import (
    Pose,
    body_speeds,
    integrate_unicycle,
    limit_command,
    unicycle_rates,
    wheel_speeds,
)


def test_unicycle_rates_eq_2_1_to_2_3():
    assert unicycle_rates(Pose(0, 0, math.pi / 2), 2.0, 0.5) == pytest.approx((0.0, 2.0, 0.5))


def test_wheel_speeds_eq_2_6_2_7_hand_values(cfg):
    # v = 0.5 m/s, omega = 1 rad/s, R = 0.0975, d = 0.381
    w_r, w_l = wheel_speeds(0.5, 1.0, cfg.robot)
    assert w_r == pytest.approx((2 * 0.5 + 0.381) / (2 * 0.0975))  # 7.0821
    assert w_l == pytest.approx((2 * 0.5 - 0.381) / (2 * 0.0975))  # 3.1744
    assert body_speeds(w_r, w_l, cfg.robot) == pytest.approx((0.5, 1.0))  # eq. 2-4, 2-5


def test_limits_keep_curvature(cfg):
    v, w = limit_command(3.0, 0.0, cfg.robot)
    assert (v, w) == pytest.approx((1.2, 0.0))
    v, w = limit_command(0.0, 10.0, cfg.robot)
    assert w == pytest.approx(math.radians(300))  # Table 4-1
    v, w = limit_command(1.2, 2.0, cfg.robot)
    w_r, w_l = wheel_speeds(v, w, cfg.robot)
    assert max(abs(w_r), abs(w_l)) == pytest.approx(1.2 / 0.0975)
    assert v / w == pytest.approx(1.2 / 2.0)
    assert limit_command(0.3, 0.2, cfg.robot) == (0.3, 0.2)
    assert limit_command(float("nan"), 0.2, cfg.robot) == (0.0, 0.0)


def test_integrate_quarter_circle():
    p = integrate_unicycle(Pose(0, 0, 0), math.pi / 2, math.pi / 2, 1.0)  # r = 1, quarter turn
    assert (p.x_m, p.y_m, p.phi_rad) == pytest.approx((1.0, 1.0, math.pi / 2))
    p = integrate_unicycle(Pose(1, 2, math.pi), 1.0, 0.0, 0.5)
    assert (p.x_m, p.y_m) == pytest.approx((0.5, 2.0))
