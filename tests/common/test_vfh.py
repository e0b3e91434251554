import dataclasses
import math

import numpy as np
import pytest

from telehaptic.common import vfh as V


def test_eq_2_17_calibration(cfg):
    c = cfg.vfh
    assert c.window_cells == 35 and c.d_max_m == pytest.approx(1.7)
    assert c.magnitude_a - c.magnitude_b_per_m2 * c.d_max_m**2 == pytest.approx(1.0)
    # a fully certain cell at the window edge has magnitude 1, eq. 2-16
    assert V.magnitudes(np.array([15.0]), np.array([1.7]), c) == pytest.approx([1.0])
    # ... and one at 1 m: a - b = 18.34 - 6 = 12.34; half certainty quarters it
    assert V.magnitudes(np.array([15.0, 7.5]), np.array([1.0, 1.0]), c) == pytest.approx([12.34, 3.085])


def test_enlargement_angle_eq_2_18():
    g = V.enlargement_angle(np.array([0.734, 0.367, 0.2, 0.0]), 0.367)
    assert g == pytest.approx([math.pi / 6, math.pi / 2, math.pi / 2, math.pi / 2])


def test_polar_histogram_sum_and_max():
    beta = np.array([0.0, 0.0, math.pi / 2])
    gamma = np.array([math.radians(12), math.radians(12), math.radians(3)])
    m = np.array([2.0, 3.0, 7.0])
    h_max = V.polar_histogram(beta, gamma, m, 72, "max")
    h_sum = V.polar_histogram(beta, gamma, m, 72, "sum")
    # 5-degree sectors: +-12 deg covers sectors 70, 71, 0, 1, 2; +-3 deg around 90 covers 18 only
    assert set(np.flatnonzero(h_max)) == {70, 71, 0, 1, 2, 18}
    assert h_max[0] == 3.0 and h_sum[0] == 5.0 and h_sum[71] == 5.0 and h_max[18] == 7.0


def test_binary_histogram_hysteresis_eq_2_22():
    prev = np.array([0, 1, 0, 1], dtype=np.uint8)
    polar = np.array([16.0, 10.0, 10.0, 4.0])
    assert V.binary_histogram(polar, prev, 5.0, 15.0).tolist() == [1, 1, 0, 0]


@pytest.mark.parametrize("c1, c2, expected", [(1, 71, 2), (71, 1, 2), (10, 40, 30), (0, 36, 36), (5.5, 70, 7.5)])
def test_sector_distance_eq_2_30_wraps(c1, c2, expected):
    assert V.sector_distance(c1, c2, 72) == expected


def test_cost_eq_2_29_with_mu_5_2_2():
    # c = 5, k_t = 10, k_theta = 0, k_prev = 70: 5*5 + 2*5 + 2*7 = 49
    assert V.cost(5, 10, 0, 70, (5, 2, 2), 72) == 49


def test_openings_wrap_around_sector_zero():
    masked = np.ones(72, dtype=np.uint8)
    masked[[70, 71, 0, 1]] = 0
    masked[[20, 21, 22, 23, 24, 25, 26, 27, 28, 29, 30, 31, 32, 33]] = 0
    runs = V.openings(masked)
    assert sorted(runs) == [(20, 33), (70, 73)]
    assert V.openings(np.zeros(72, dtype=np.uint8)) == [(0, 71)]
    assert V.openings(np.ones(72, dtype=np.uint8)) == []


def test_candidates_eq_2_27_2_28():
    # narrow (4 sectors <= s_max): the centre of the gap, across the wrap
    assert V.candidates([(70, 73)], 40.0, 10, 72) == [pytest.approx(71.5)]
    # wide (14 > 10): both sides at s_max/2 from the borders, and the target if between
    assert V.candidates([(20, 33)], 27.0, 10, 72) == [25.0, 28.0, 27.0]
    assert V.candidates([(20, 33)], 50.0, 10, 72) == [25.0, 28.0]


def test_select_direction_prefers_target_side():
    cands = [25.0, 28.0, 27.0]
    # mu1 = 5 > mu2 + mu3: the target sector always wins (g(27) = 108 < g(25) = 110)
    assert V.select_direction(cands, 27.0, 0.0, 0.0, (5, 2, 2), 72) == 27.0
    # with mu1 < mu2 + mu3 the pull of the heading and the previous direction wins
    assert V.select_direction(cands, 27.0, 10.0, 10.0, (1, 2, 2), 72) == 25.0
    assert V.select_direction([], 27.0, 0.0, 0.0, (5, 2, 2), 72) is None


def test_turning_limits_and_mask():
    # robot at origin heading +x, turning radius 0.5, r_rs 0.4: a cell at (0.3, -0.6) sits on the
    # right trajectory circle (centre (0, -0.5)), one at (0.3, 1.6) is far from the left one (0, 0.5).
    cells = V.ActiveCells(
        np.array([[0.3, -0.6], [0.3, 1.6]]),
        np.array([15.0, 15.0]),
        np.hypot([0.3, 0.3], [-0.6, 1.6]),
        np.arctan2([-0.6, 1.6], [0.3, 0.3]),
    )
    phi_r, phi_l = V.turning_limits(cells, 0.0, 0.0, 0.0, 0.5, 0.4, 3)
    assert phi_r == pytest.approx(math.atan2(-0.6, 0.3))
    assert phi_l == pytest.approx(math.pi)
    masked = V.masked_histogram(np.zeros(72, dtype=np.uint8), 0.0, phi_r, phi_l)
    # blocked from phi_r (-63.4 deg) clockwise round to the back; free from -60 deg up to 175 deg
    assert masked[59] == 1 and masked[60] == 0 and masked[0] == 0 and masked[35] == 0 and masked[36] == 1


def test_grid_update_histogramic(cfg):
    c = cfg.vfh
    grid = V.empty_grid(4.0, 4.0, 0.1)
    sensor = np.array([[0.55, 2.05]])
    east = np.array([[1.0, 0.0]])
    for _ in range(6):
        grid = V.update_grid(grid, sensor, east, np.array([2.0]), 3.0, c)
    ix, iy = grid.index(np.array([2.55, 2.05]))
    assert grid.cells[iy, ix] == 15  # 6 hits x 3, capped at 15
    assert grid.cells[iy, ix - 5] == 0
    grid = dataclasses.replace(grid, cells=np.full_like(grid.cells, 4))
    grid = V.update_grid(grid, sensor, east, np.array([3.0]), 3.0, c)  # max range: no echo
    assert grid.cells[iy, ix] == 3 and grid.cells[iy, ix + 9] == 3 and grid.cells[iy + 3, ix] == 4


def test_force_eq_3_6_normalised(cfg):
    c = cfg.vfh
    r_rs = cfg.robot.swing_radius_m + c.safety_distance_m
    m_ref = c.magnitude_a - c.magnitude_b_per_m2 * r_rs**2  # certain cell touching the robot
    polar = np.zeros(72)
    polar[3] = 11.0  # 15 deg: within +-30 deg of heading 0
    polar[10] = 50.0  # 50 deg: outside
    force, direction = V.force_from_polar(polar, 0.0, c, r_rs)
    assert force == pytest.approx((11.0 - c.tau_low) / (m_ref - c.tau_low))
    assert direction == pytest.approx(math.radians(15))
    polar[3] = c.tau_low - 0.1  # what VFH+ calls free gives no force
    assert V.force_from_polar(polar, 0.0, c, r_rs)[0] == 0.0
    polar[0] = 1e6
    assert V.force_from_polar(polar, 0.0, c, r_rs)[0] == 1.0


def test_step_steers_round_a_wall_and_feels_it(cfg):
    """A wall 0.6 m ahead (inside the 0.73 m where a certain cell exceeds tau_high), across the
    path to the goal: VFH+ blocks straight ahead, picks a side, and the force rises."""
    from telehaptic.common.sonar import SONAR_DIR, SONAR_XY_M

    c = cfg.vfh
    state = V.initial_state(10.0, 10.0, c)
    x, y, th = 2.0, 5.0, 0.0
    # synthetic readings of a wall at x = 2.6 spanning y in [4, 6]
    ranges = np.full(16, 2.0)
    for i in range(16):
        d = SONAR_DIR[i]
        if d[0] > 1e-6:
            t = (2.6 - x - SONAR_XY_M[i, 0]) / d[0]
            hit_y = y + SONAR_XY_M[i, 1] + t * d[1]
            if 0 < t < 2.0 and 4.0 <= hit_y <= 6.0:
                ranges[i] = t
    for _ in range(5):
        scan = V.VfhScan(x, y, th, 0.3, (8.0, 5.0), SONAR_XY_M + [x, y], SONAR_DIR, ranges)
        robot = V.VfhRobot(2.0, cfg.robot.swing_radius_m, cfg.robot.max_turn_rate_radps)
        res, state = V.vfh_step(state, scan, robot, c)
    assert res.binary[0] == 1 and res.masked[0] == 1  # straight ahead is blocked
    assert res.direction_rad is not None and abs(math.sin(res.direction_rad)) > 0.3
    assert 0.2 < res.force <= 1.0 and res.force_vec[0] < 0
