import math

import numpy as np
import pytest

from telehaptic.common.automaton import Guidance, State, avoid_obstacles, blend, go_to_goal, guide, next_state
from telehaptic.common.sonar import sonar_points, to_world


def _guide(cfg, dists, prev=State.NO_OBSTACLE, pose=(1.0, 1.0, 0.0), goal=(8.0, 1.0), **kw):
    """Guidance from distances measured from the body (the points are placed to match)."""
    x, y, phi = pose
    pts = to_world(sonar_points(dists), x, y, phi)
    prev = prev if isinstance(prev, Guidance) else Guidance(prev, 0.0, 0.0)
    return guide(prev, x, y, phi, goal, 0.2, dists, pts, cfg.automaton, **kw)


def test_body_distances():
    from telehaptic.common.automaton import body_distances

    assert body_distances(np.array([[0.5, 0.0], [0.0, -0.3]]), 0.267) == pytest.approx([0.233, 0.033])


@pytest.mark.parametrize(
    "front_min, goal_dist, prev, expected",
    [
        (2.0, 5.0, State.NO_OBSTACLE, State.NO_OBSTACLE),
        (0.5, 5.0, State.NO_OBSTACLE, State.AT_OBSTACLE),  # d_min < d < d_obs = 0.7
        (0.05, 5.0, State.AT_OBSTACLE, State.UNSAFE),  # d < d_min = 0.10
        (0.12, 5.0, State.UNSAFE, State.UNSAFE),  # held until 0.15 (hysteresis)
        (0.16, 5.0, State.UNSAFE, State.AT_OBSTACLE),
        (2.0, 0.8, State.NO_OBSTACLE, State.CLOSE_TO_GOAL),  # within d_a = 1 m
        (0.05, 0.1, State.UNSAFE, State.AT_GOAL),  # at goal wins
    ],
)
def test_guards_of_fig_3_1(cfg, front_min, goal_dist, prev, expected):
    assert next_state(prev, front_min, goal_dist, 0.2, cfg.automaton) == expected


def test_go_to_goal_eq_3_2():
    assert go_to_goal(1.0, 2.0, (4.0, 6.0)) == pytest.approx([3.0, 4.0])


def test_avoid_obstacles_eq_3_4_points_to_free_side(cfg):
    ranges = np.full(16, 2.0)
    ranges[[0, 1, 2, 3]] = 0.4  # obstacle on the left front
    u = avoid_obstacles(to_world(sonar_points(ranges), 0.0, 0.0, 0.0), 0.0, 0.0, cfg.automaton.gains_k)
    assert u[1] < 0.0 and u[0] > 0.0  # to the right and ahead
    # K weighs sonar i's vector by K_i: with one sonar's gain, the sum is that sonar's vector times K_i
    k = (0, 0, 0, 2.0, 0, 0, 0, 0)
    pts = to_world(sonar_points(np.full(16, 1.0)), 0.0, 0.0, 0.0)
    assert avoid_obstacles(pts, 0.0, 0.0, k) == pytest.approx(2.0 * pts[3])


def test_blend_eq_3_3():
    gamma = blend(np.array([10.0, 0.0]), np.array([0.0, -0.5]), 0.1)
    assert gamma == pytest.approx(math.atan2(-0.9, 0.1))
    assert blend(np.array([1.0, 1.0]), np.zeros(2), 0.1) == pytest.approx(math.pi / 4)


def test_states_set_direction_and_caps(cfg):
    a = cfg.automaton
    g = _guide(cfg, np.full(16, 2.0))
    assert g.state == State.NO_OBSTACLE and g.gamma_rad == pytest.approx(0.0) and g.speed_cap_mps == a.v_max_mps
    ranges = np.full(16, 2.0)
    ranges[[0, 1, 2]] = 0.5
    g = _guide(cfg, ranges)
    assert g.state == State.AT_OBSTACLE and g.gamma_rad < 0.0 and g.takeover_v_mps is None
    assert _guide(cfg, ranges, avoid_direction_rad=0.3).gamma_rad == 0.3  # VFH+ steering direction
    ranges[3] = 0.05
    g = _guide(cfg, ranges, pose=(1.0, 1.0, 0.4))
    assert g.state == State.UNSAFE and g.gamma_rad == pytest.approx(0.4 + math.pi)
    assert g.takeover_v_mps == 0.0 and g.speed_cap_mps == 0.0
    assert g.takeover_omega_radps == pytest.approx(-math.radians(a.unsafe_turn_dps))  # obstacle left: turn right
    right = np.full(16, 2.0)
    right[5] = 0.05
    g_right = _guide(cfg, right)
    assert g_right.takeover_omega_radps > 0.0
    # the sense is kept while unsafe, even when the nearest obstacle moves to the other side
    assert _guide(cfg, ranges, prev=g_right).takeover_omega_radps > 0.0
    g = _guide(cfg, np.full(16, 2.0), pose=(7.5, 1.0, 0.0))
    assert g.state == State.CLOSE_TO_GOAL and g.speed_cap_mps == pytest.approx(a.iota * a.v_max_mps)
    g = _guide(cfg, np.full(16, 2.0), pose=(7.9, 1.0, 0.0))
    assert g.state == State.AT_GOAL and g.speed_cap_mps == 0.0


def test_rear_guard_stops_reversing_when_something_is_behind(cfg):
    """The guards of Fig. 3-1 look ahead only; reversing is capped at 0 once a rear
    sonar (8-15) reads below d_min, and allowed up to the speed cap otherwise."""
    a = cfg.automaton
    clear = _guide(cfg, np.full(16, 2.0))
    assert clear.reverse_cap_mps == clear.speed_cap_mps == a.v_max_mps
    for sonar in range(8, 16):
        ranges = np.full(16, 2.0)
        ranges[sonar] = a.d_min_m - 0.01
        g = _guide(cfg, ranges)
        assert g.takeover_v_mps is None and g.speed_cap_mps == a.v_max_mps  # ahead: unchanged
        assert g.reverse_cap_mps == 0.0
    ranges = np.full(16, 2.0)
    ranges[11] = a.d_min_m  # exactly d_min: still clear
    assert _guide(cfg, ranges).reverse_cap_mps == a.v_max_mps
    ranges[[0, 1]] = 0.5  # at obstacle, and close to goal, keep the rule
    ranges[12] = 0.05
    assert _guide(cfg, ranges).state == State.AT_OBSTACLE and _guide(cfg, ranges).reverse_cap_mps == 0.0
    near = _guide(cfg, np.full(16, 2.0), pose=(7.5, 1.0, 0.0))
    assert near.state == State.CLOSE_TO_GOAL and near.reverse_cap_mps == pytest.approx(a.iota * a.v_max_mps)


def test_at_obstacle_is_seen_by_every_sonar_unsafe_only_ahead(cfg):
    """Section 3-1-1: "at obstacle" when a sensed distance d_s,i is below d_obs, any i;
    the take-over of "unsafe" (which turns the front away) only for what is ahead."""
    a = cfg.automaton
    assert next_state(State.NO_OBSTACLE, 2.0, 5.0, 0.2, a, nearest_m=0.5) == State.AT_OBSTACLE
    assert next_state(State.NO_OBSTACLE, 2.0, 5.0, 0.2, a, nearest_m=0.05) == State.AT_OBSTACLE
    behind = np.full(16, 2.0)
    behind[12] = 0.5  # a sphere behind, the front clear
    g = _guide(cfg, behind, avoid_direction_rad=1.2)
    assert g.state == State.AT_OBSTACLE and g.gamma_rad == 1.2 and g.takeover_v_mps is None
    behind[12] = 0.05  # touching behind: no take-over, no reversing
    g = _guide(cfg, behind)
    assert g.state == State.AT_OBSTACLE and g.takeover_v_mps is None and g.reverse_cap_mps == 0.0


def test_the_thesis_unsafe_only_turns_the_guidance_round(cfg):
    """automaton.unsafe = "thesis" (section 3-1-1 as written): gamma_c = phi + pi for the
    operator's PD to steer to; no take-over, the speed the wave gives (v_max cap)."""
    from dataclasses import replace

    thesis = replace(cfg, automaton=replace(cfg.automaton, unsafe="thesis"))
    ranges = np.full(16, 2.0)
    ranges[3] = 0.05
    g = _guide(thesis, ranges, pose=(1.0, 1.0, 0.4))
    assert g.state == State.UNSAFE and g.gamma_rad == pytest.approx(0.4 + math.pi)
    assert g.takeover_v_mps is None and g.takeover_omega_radps == 0.0
    assert g.speed_cap_mps == cfg.automaton.v_max_mps
    assert _guide(cfg, ranges, pose=(1.0, 1.0, 0.4)).takeover_v_mps == 0.0  # "spin" takes over
