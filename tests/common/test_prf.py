import math

import numpy as np
import pytest

from telehaptic.common.config import PrfConfig
from telehaptic.common.prf import (
    aggregate,
    lookahead_distance,
    prf_force,
    radial_directions,
    risk,
    shape,
    stopping_distance,
)

# Fig. 2-5: r_pz = 1.5 m, a_max = 1 m/s^2, d_min = 4.5 m (= 3 r_pz), t_ahead = 2 s.
FIG_2_5 = PrfConfig(r_pz_m=1.5, a_max=1.0, d_min_m=4.5, t_ahead_s=2.0, shape="linear", aggregation="max_min", psi=1.0)


def test_stopping_and_lookahead_eq_2_9_2_10():
    assert stopping_distance(4.0, 1.0) == 8.0
    assert lookahead_distance(4.0, 2.0) == 8.0
    assert stopping_distance(1.2, 2.0) == pytest.approx(0.36)


@pytest.mark.parametrize(
    "kind, x, expected",
    [
        ("linear", 0.25, 0.75),
        ("cosine", 0.5, 0.5),
        ("cosine", 0.25, 0.5 * math.cos(math.pi / 4) + 0.5),
        ("shifted_cosine", 0.5, 1 - math.sin(math.pi / 4)),
        ("linear", 0.0, 1.0),
        ("cosine", 1.0, 0.0),
        ("shifted_cosine", 1.0, 0.0),
        ("shifted_cosine", 0.0, 1.0),
    ],
)
def test_shapes_eq_2_12_to_2_14(kind, x, expected):
    assert shape(np.array(x), kind) == pytest.approx(expected)


def test_fig_2_5_zero_velocity_is_a_ring():
    # v = 0: critical disc r_pz = 1.5, outline r_pz + d_min = 6, d0 = 4.5 in every direction.
    angles = np.linspace(0, 2 * np.pi, 13)
    for radius, expected in [(1.0, 1.0), (1.5, 1.0), (3.0, 1 - 1.5 / 4.5), (5.25, 1 - 3.75 / 4.5), (6.5, 0.0)]:
        pts = radius * np.stack([np.cos(angles), np.sin(angles)], axis=1)
        assert risk(pts, np.zeros(2), FIG_2_5) == pytest.approx(np.full(13, expected))


def test_fig_2_5_at_4_mps():
    # d_stop = 8 m, d_ahead = 8 m: critical capsule to x = 8 (radius 1.5), outline to x = 16 (radius 6).
    pts = np.array(
        [
            [12.0, 0.0],  # d = 12 - 8 - 1.5 = 2.5, d0 = 22 - 9.5 = 12.5 -> 0.8
            [0.0, 4.0],  # beside the robot: d = 2.5, d0 = 4.5 -> 0.444
            [4.0, 1.0],  # inside the critical region -> 1
            [-3.0, 0.0],  # behind: d = 1.5, d0 = 4.5 -> 0.667
            [23.0, 0.0],  # beyond the outline -> 0
            [16.0, 5.9],  # just inside the end cap of the outline
        ]
    )
    p = risk(pts, np.array([4.0, 0.0]), FIG_2_5)
    assert p[:5] == pytest.approx([0.8, 1 - 2.5 / 4.5, 1.0, 1 - 1.5 / 4.5, 0.0])
    assert 0.0 < p[5] < 0.05
    # The field turns with the velocity vector.
    p_rot = risk(pts[:, ::-1] * [1, 1], np.array([0.0, 4.0]), FIG_2_5)
    assert p_rot[:5] == pytest.approx(p[:5])


def test_risk_grows_monotonically_towards_the_robot():
    xs = np.linspace(0.3, 2.5, 50)
    p = risk(
        np.stack([xs, np.zeros_like(xs)], axis=1),
        np.array([1.0, 0.0]),
        PrfConfig(0.25, 2.0, 0.1, 1.0, "cosine", "max_min", 1.0),
    )
    assert np.all(np.diff(p) <= 1e-12) and p[0] == 1.0 and p[-1] == 0.0


def test_radial_direction_points_to_centre():
    d = radial_directions(np.array([[2.0, 0.0], [0.0, -3.0], [0.0, 0.0]]))
    assert d == pytest.approx(np.array([[-1.0, 0.0], [0.0, 1.0], [0.0, 0.0]]))


def test_aggregations():
    rv = np.array([[-0.6, 0.2], [-0.3, -0.5], [0.1, 0.0]])
    assert aggregate(rv, "max_min") == pytest.approx([0.1 - 0.6, 0.2 - 0.5])
    assert aggregate(rv, "mean") == pytest.approx(rv.mean(axis=0))
    s = aggregate(rv, "sum")  # (-0.8, -0.3), |.| < 1
    assert s == pytest.approx([-0.8, -0.3])
    big = aggregate(np.array([[-0.9, 0.0], [-0.9, 0.0]]), "sum")
    assert np.hypot(*big) == pytest.approx(1.0)  # limited to one
    # max_min does not add two risks from the same side: a wall seen twice is one wall
    assert aggregate(np.array([[-0.9, 0.0], [-0.9, 0.0]]), "max_min") == pytest.approx([-0.9, 0.0])
    assert aggregate(np.zeros((0, 2)), "max_min") == pytest.approx([0.0, 0.0])


def test_force_opposes_heading_and_is_bounded(cfg):
    prf = cfg.prf
    vec, scalar = prf_force(np.array([[0.4, 0.0]]), np.array([0.5, 0.0]), prf)
    assert scalar > 0.5 and vec[0] < 0 and vec[1] == pytest.approx(0.0)
    assert scalar == pytest.approx(-vec[0])
    # An obstacle behind pushes forward: no force against the heading.
    _, behind = prf_force(np.array([[-0.4, 0.0]]), np.array([0.0, 0.0]), prf)
    assert behind == 0.0
    # Zero velocity and an obstacle at the centre point are defined.
    vec0, s0 = prf_force(np.array([[0.0, 0.0], [3.0, 3.0]]), np.zeros(2), prf)
    assert np.all(np.isfinite(vec0)) and 0.0 <= s0 <= prf.psi
    # psi scales
    _, scaled = prf_force(
        np.array([[0.4, 0.0]]),
        np.array([0.5, 0.0]),
        PrfConfig(prf.r_pz_m, prf.a_max, prf.d_min_m, prf.t_ahead_s, prf.shape, prf.aggregation, 4.0),
    )
    assert scaled == pytest.approx(4 * scalar)
