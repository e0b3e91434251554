"""The shared-control automaton of Fig. 3-1 (section 3-1-1).

States and guards, in order of precedence:
  at goal        robot centre within the goal radius;
  unsafe         a front sonar reads below d_min; held until every front
                 sonar reads at least unsafe_release_m (the thesis drives
                 away "until at obstacle is reached");
  at obstacle    a front sonar reads below d_obs;
  close to goal  within d_a of the goal;
  no obstacle    otherwise.
The front sonars are 0-7, the ones the gain vector K weighs (section 4-1-6).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import IntEnum

import numpy as np

from .config import AutomatonConfig
from .sonar import FRONT


class State(IntEnum):
    NO_OBSTACLE = 0
    AT_OBSTACLE = 1
    UNSAFE = 2
    CLOSE_TO_GOAL = 3
    AT_GOAL = 4


@dataclass(frozen=True)
class Guidance:
    """What the automaton decides for one tick."""

    state: State
    gamma_rad: float          # guidance direction gamma_c, world frame
    speed_cap_mps: float      # |v| allowed to the operator's command
    takeover_v_mps: float | None = None  # unsafe: the slave drives itself at this v


def next_state(prev: State, front_min_m: float, goal_dist_m: float, goal_radius_m: float,
               cfg: AutomatonConfig) -> State:
    """The guards of Fig. 3-1."""
    if goal_dist_m <= goal_radius_m:
        return State.AT_GOAL
    if front_min_m < cfg.d_min_m or (prev == State.UNSAFE and front_min_m < cfg.unsafe_release_m):
        return State.UNSAFE
    if front_min_m < cfg.d_obs_m:
        return State.AT_OBSTACLE
    if goal_dist_m <= cfg.d_near_goal_m:
        return State.CLOSE_TO_GOAL
    return State.NO_OBSTACLE


def go_to_goal(x_m: float, y_m: float, goal_xy: tuple[float, float]) -> np.ndarray:
    """U_GTG = (g_x - x, g_y - y), eq. 3-2."""
    return np.array([goal_xy[0] - x_m, goal_xy[1] - y_m])


def avoid_obstacles(points_world: np.ndarray, x_m: float, y_m: float, gains_k: tuple[float, ...]) -> np.ndarray:
    """U_AO = sum_i (d_wf(i) - r) K_i over the front sonars, eq. 3-4.

    Sonars that see nothing report max range, so free directions weigh most
    and the sum points away from obstacles.
    """
    rel = np.asarray(points_world)[FRONT] - np.array([x_m, y_m])
    return (rel * np.asarray(gains_k)[:, None]).sum(axis=0)


def _unit(vec: np.ndarray) -> np.ndarray:
    norm = float(np.hypot(vec[0], vec[1]))
    return vec / norm if norm > 0.0 else np.zeros(2)


def blend(u_gtg: np.ndarray, u_ao: np.ndarray, alpha: float) -> float:
    """gamma_c = atan(alpha U_GTG + (1 - alpha) U_AO) on unit vectors, eq. 3-3."""
    u = alpha * _unit(u_gtg) + (1.0 - alpha) * _unit(u_ao)
    if not np.any(u):
        u = u_gtg
    return math.atan2(u[1], u[0])


def guide(prev: State, x_m: float, y_m: float, phi_rad: float, goal_xy: tuple[float, float],
          goal_radius_m: float, ranges_m: np.ndarray, points_world: np.ndarray,
          cfg: AutomatonConfig, avoid_direction_rad: float | None = None) -> Guidance:
    """One automaton step: state, gamma_c and the speed cap.

    `avoid_direction_rad` replaces the blend of eq. 3-3 in "at obstacle" (VFH+
    passes its steering direction, which already weighs the goal by mu_1).
    """
    ranges = np.asarray(ranges_m, dtype=float)
    front_min = float(ranges[FRONT].min())
    u_gtg = go_to_goal(x_m, y_m, goal_xy)
    goal_dist = float(np.hypot(u_gtg[0], u_gtg[1]))
    state = next_state(prev, front_min, goal_dist, goal_radius_m, cfg)
    gamma_gtg = math.atan2(u_gtg[1], u_gtg[0])                              # eq. 3-2
    cap = cfg.v_max_mps * (cfg.iota if goal_dist <= cfg.d_near_goal_m else 1.0)
    if state == State.AT_GOAL:
        return Guidance(state, gamma_gtg, 0.0)
    if state == State.UNSAFE:
        # Take-over: gamma_c = phi + pi, i.e. back away along the heading,
        # unless a rear sonar says the way back is blocked too.
        rear_clear = float(ranges[8:].min()) >= cfg.d_min_m
        return Guidance(state, phi_rad + math.pi, 0.0,
                        -cfg.unsafe_reverse_mps if rear_clear else 0.0)
    if state == State.AT_OBSTACLE:
        if avoid_direction_rad is not None:
            gamma = avoid_direction_rad
        else:
            gamma = blend(u_gtg, avoid_obstacles(points_world, x_m, y_m, cfg.gains_k), cfg.alpha)
        return Guidance(state, gamma, cap)
    if state == State.CLOSE_TO_GOAL:
        return Guidance(state, gamma_gtg, cfg.iota * cfg.v_max_mps)
    return Guidance(state, gamma_gtg, cap)
