"""The shared-control automaton of Fig. 3-1 (section 3-1-1).

States and guards, in order of precedence:
  at goal        robot centre within the goal radius;
  unsafe         a front sonar reads below d_min; held until every front
                 sonar reads at least unsafe_release_m (the thesis drives
                 away "until at obstacle is reached");
  at obstacle    any sonar reads below d_obs (section 3-1-1: "the sensed
                 distance d_s,i"; "no obstacle" is "no obstacle detected
                 within d_obs");
  close to goal  within d_a of the goal;
  no obstacle    otherwise.
The front sonars are 0-7, the ones the gain vector K weighs (section 4-1-6).
Unsafe looks ahead only (CHOICE): its take-over turns the front away, which
helps only against what is in front. A robot that had just turned away from
an obstacle used to fall back to "no obstacle" and be steered straight back
into it (a VFH+ run caught for good in front of a sphere under delay); seen
by every sonar, the obstacle keeps it "at obstacle", on VFH+'s direction.
Rear guard (CHOICE): the wave transform drives the robot backwards whenever
the force outweighs the operator's wave (eq. 3-7), and unsafe does not see
behind it; so reversing is allowed only while every rear sonar (8-15) reads
at least d_min.
A sonar's distance is measured from the robot's body (the collision circle)
to the point it saw, not from the transducer: the P3-DX's sonars sit up to
12 cm inside its swing circle, and 10 cm from a transducer would already be a
contact.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import IntEnum

import numpy as np

from .config import AutomatonConfig
from .sonar import FRONT, REAR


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
    gamma_rad: float  # guidance direction gamma_c, world frame
    speed_cap_mps: float  # |v| allowed to the operator's command
    takeover_v_mps: float | None = None  # unsafe: the slave drives itself at this v ...
    takeover_omega_radps: float = 0.0  # ... and this turn rate
    reverse_cap_mps: float = 0.0  # |v| allowed backwards (rear guard)


def next_state(
    prev: State,
    front_min_m: float,
    goal_dist_m: float,
    goal_radius_m: float,
    cfg: AutomatonConfig,
    nearest_m: float | None = None,
) -> State:
    """The guards of Fig. 3-1. `nearest_m`: the nearest reading of any sonar (default: the front's)."""
    nearest = front_min_m if nearest_m is None else nearest_m
    if goal_dist_m <= goal_radius_m:
        return State.AT_GOAL
    if front_min_m < cfg.d_min_m or (prev == State.UNSAFE and front_min_m < cfg.unsafe_release_m):
        return State.UNSAFE
    if nearest < cfg.d_obs_m:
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


def body_distances(points_robot: np.ndarray, body_radius_m: float) -> np.ndarray:
    """Distance from the body's surface to each sonar point (robot frame)."""
    pts = np.asarray(points_robot)
    return np.hypot(pts[:, 0], pts[:, 1]) - body_radius_m


def guide(
    prev: Guidance,
    x_m: float,
    y_m: float,
    phi_rad: float,
    goal_xy: tuple[float, float],
    goal_radius_m: float,
    distances_m: np.ndarray,
    points_world: np.ndarray,
    cfg: AutomatonConfig,
    avoid_direction_rad: float | None = None,
) -> Guidance:
    """One automaton step: state, gamma_c and the speed cap.

    `distances_m` are the 16 sonars' distances from the body (`body_distances`),
    `points_world` the points they saw. `avoid_direction_rad` replaces the
    blend of eq. 3-3 in "at obstacle" (VFH+ passes its steering direction,
    which already weighs the goal by mu_1).
    """
    ranges = np.asarray(distances_m, dtype=float)
    front_min = float(ranges[FRONT].min())
    rear_clear = float(ranges[REAR].min()) >= cfg.d_min_m
    u_gtg = go_to_goal(x_m, y_m, goal_xy)
    goal_dist = float(np.hypot(u_gtg[0], u_gtg[1]))
    state = next_state(prev.state, front_min, goal_dist, goal_radius_m, cfg, float(ranges.min()))
    gamma_gtg = math.atan2(u_gtg[1], u_gtg[0])  # eq. 3-2
    cap = cfg.v_max_mps * (cfg.iota if goal_dist <= cfg.d_near_goal_m else 1.0)
    if state == State.AT_GOAL:
        return Guidance(state, gamma_gtg, 0.0)
    if state == State.UNSAFE and cfg.unsafe == "thesis":
        # section 3-1-1 as written: "drive away" by the guidance gamma_c = phi + pi alone;
        # the operator steers there through the round trip, no speed cap but v_max's
        return Guidance(state, phi_rad + math.pi, cap, reverse_cap_mps=cap if rear_clear else 0.0)
    if state == State.UNSAFE:
        # Take-over towards gamma_c = phi + pi: the P3-DX turns on the spot (turn
        # radius 0, Table 4-1), which its round body can always do without contact,
        # in the sense that takes the front away from the nearest obstacle, kept
        # until the state is left (else the robot would rock between two sides).
        if prev.state == State.UNSAFE and prev.takeover_omega_radps != 0.0:
            sense = math.copysign(1.0, prev.takeover_omega_radps)
        else:
            sense = -1.0 if int(np.argmin(ranges[FRONT])) < 4 else 1.0  # sonars 0-3 look left
        return Guidance(state, phi_rad + math.pi, 0.0, 0.0, sense * math.radians(cfg.unsafe_turn_dps))
    if state == State.AT_OBSTACLE:
        if avoid_direction_rad is not None:
            gamma = avoid_direction_rad
        else:
            gamma = blend(u_gtg, avoid_obstacles(points_world, x_m, y_m, cfg.gains_k), cfg.alpha)
        return Guidance(state, gamma, cap, reverse_cap_mps=cap if rear_clear else 0.0)
    if state == State.CLOSE_TO_GOAL:
        cap = cfg.iota * cfg.v_max_mps
        return Guidance(state, gamma_gtg, cap, reverse_cap_mps=cap if rear_clear else 0.0)
    return Guidance(state, gamma_gtg, cap, reverse_cap_mps=cap if rear_clear else 0.0)
