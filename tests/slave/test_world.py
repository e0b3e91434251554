import math

import numpy as np
import pytest

from telehaptic.common.kinematics import Pose
from telehaptic.common.maps import map_from_dict
from telehaptic.common.sonar import SONAR_HEADING_RAD, SONAR_XY_M
from telehaptic.slave.world import World


def _spec(walls=(), circles=()):
    return map_from_dict(
        {
            "name": "t",
            "size_m": [10.0, 10.0],
            "start": {"x": 2.0, "y": 5.0, "theta_deg": 0.0},
            "goal": {"x": 9.0, "y": 9.0, "radius_m": 0.2},
            "walls": [{"from": list(a), "to": list(b), "thickness_m": t} for a, b, t in walls],
            "circles": [{"center": list(c), "radius_m": r} for c, r in circles],
        },
        "test",
        0.267,
    )


def test_sonar_reads_a_wall_at_known_distance_and_angle(cfg):
    # A wall (surface at x = 3.95) across the whole world, robot at x = 2 facing +x.
    world = World(_spec(walls=[((4.0, 0.0), (4.0, 10.0), 0.1)]), cfg.robot, cfg.sonar, Pose(2.0, 5.0, 0.0))
    r = world.sense(None)
    for i in (2, 3, 4, 5):  # the front sonars at +-10 and +-30 deg
        sx = SONAR_XY_M[i, 0]
        # the nearest ray of the 15-degree fan is the one closest to the wall's normal
        half = math.radians(cfg.sonar.beam_width_deg / 2)
        best_angle = max(abs(SONAR_HEADING_RAD[i]) - half, 0.0)
        expected = (3.95 - 2.0 - sx) / math.cos(best_angle)
        assert r[i] == pytest.approx(expected, abs=1e-6)
    assert r[0] == cfg.sonar.max_range_m and r[7] == cfg.sonar.max_range_m  # the sides see nothing
    assert r[11] == pytest.approx((2.0 - 0.255) / math.cos(math.radians(2.5)))  # the rear sees x = 0


def test_sonar_turns_with_the_robot(cfg):
    world = World(_spec(walls=[((4.0, 0.0), (4.0, 10.0), 0.1)]), cfg.robot, cfg.sonar, Pose(3.0, 5.0, math.pi / 2))
    r = world.sense(None)
    # facing +y, the wall is to the right: sonar 7 (-90 deg, at y = -0.136 in the robot frame)
    assert r[7] == pytest.approx(3.95 - 3.0 - 0.136, abs=1e-6)


def test_sonar_noise_is_seeded_and_clipped(cfg):
    import dataclasses

    sonar = dataclasses.replace(cfg.sonar, noise_std_m=0.2, median_window=1)  # the raw reading
    world = World(_spec(walls=[((4.0, 0.0), (4.0, 10.0), 0.1)]), cfg.robot, sonar, Pose(2.5, 5.0, 0.0))
    a = world.sense(np.random.default_rng(3))
    b = world.sense(np.random.default_rng(3))
    clean = world.sense(None)
    assert np.array_equal(a, b) and not np.array_equal(a, clean)
    assert a.min() >= 0.0 and a.max() <= sonar.max_range_m
    draws = np.concatenate([world.sense(np.random.default_rng(s))[3:5] - clean[3:5] for s in range(400)])
    assert draws.std() == pytest.approx(0.2, rel=0.1)  # front readings (~1.3 m) are far from the clip limits
    assert abs(draws.mean()) < 0.03


def test_collision_with_wall_circle_and_boundary(cfg):
    spec = _spec(walls=[((4.0, 0.0), (4.0, 4.0), 0.1)], circles=[((6.0, 6.0), 0.4)])
    world = World(spec, cfg.robot, cfg.sonar, Pose(2.0, 5.0, 0.0))
    assert world.contact() is None and world.clearance_m() == pytest.approx(2.0 - 0.267, abs=1e-6)  # the boundary x = 0
    world.pose = Pose(4.0 - 0.05 - 0.26, 2.0, 0.0)  # 7 mm into the wall
    world.move(0.0, 0.0, 0.1)
    assert world.contact() == "wall 0"
    world.pose = Pose(4.0 - 0.05 - 0.27, 2.0, 0.0)  # 3 mm clear
    world.move(0.0, 0.0, 0.1)
    assert world.contact() is None
    world.pose = Pose(6.0, 6.0 - 0.4 - 0.2, 0.0)
    world.move(0.0, 0.0, 0.1)
    assert world.contact() == "circle 0"
    world.pose = Pose(0.2, 8.0, 0.0)
    world.move(0.0, 0.0, 0.1)
    assert world.contact() == "boundary"


def test_move_follows_the_exact_arc(cfg):
    world = World(_spec(), cfg.robot, cfg.sonar, Pose(2.0, 5.0, 0.0))
    for _ in range(10):
        world.move(math.pi / 4, math.pi / 4, 0.2)  # a quarter circle of radius 1 m in 2 s
    assert (world.pose.x_m, world.pose.y_m) == pytest.approx((3.0, 6.0))


def test_the_median_window_rejects_a_single_outlier():
    import numpy as np

    from telehaptic.common.sonar import median_filter

    history: tuple = ()
    readings = [np.full(16, 1.0), np.full(16, 1.0), np.full(16, 1.0)]
    readings[1][4] = 0.02  # one reading of sonar 4 lands on the robot
    out = []
    for r in readings:
        filtered, history = median_filter(history, r, 3)
        out.append(filtered[4])
    assert out[1] > 0.5 and out[2] == 1.0  # the outlier never comes through
    same, kept = median_filter((), readings[1], 1)
    assert same is readings[1] and kept == ()  # window 1: the raw reading (the thesis)
    step = [np.full(16, 1.0)] * 2 + [np.full(16, 0.5)] * 2
    history = ()
    for r in step:
        filtered, history = median_filter(history, r, 3)
    assert filtered[0] == 0.5  # a real change comes through after (window + 1) / 2 readings
