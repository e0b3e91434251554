"""Unicycle and differential-drive kinematics of the P3-DX (eq. 2-1 ... 2-7)."""

from __future__ import annotations

import math
from dataclasses import dataclass

from .angles import wrap_angle
from .config import RobotConfig


@dataclass(frozen=True)
class Pose:
    """Robot pose in the world frame: position in m, heading phi in rad."""

    x_m: float
    y_m: float
    phi_rad: float


def unicycle_rates(pose: Pose, v_mps: float, omega_radps: float) -> tuple[float, float, float]:
    """(x_dot, y_dot, phi_dot) of the unicycle, eq. 2-1 ... 2-3."""
    return (
        v_mps * math.cos(pose.phi_rad),  # eq. 2-1
        v_mps * math.sin(pose.phi_rad),  # eq. 2-2
        omega_radps,
    )  # eq. 2-3


def integrate_unicycle(pose: Pose, v_mps: float, omega_radps: float, dt_s: float) -> Pose:
    """Exact pose after dt with constant (v, omega): arcs, not Euler steps."""
    phi1 = pose.phi_rad + omega_radps * dt_s
    if abs(omega_radps) < 1e-9:
        x = pose.x_m + v_mps * dt_s * math.cos(pose.phi_rad)
        y = pose.y_m + v_mps * dt_s * math.sin(pose.phi_rad)
    else:
        r = v_mps / omega_radps
        x = pose.x_m + r * (math.sin(phi1) - math.sin(pose.phi_rad))
        y = pose.y_m - r * (math.cos(phi1) - math.cos(pose.phi_rad))
    return Pose(x, y, wrap_angle(phi1))


def wheel_speeds(v_mps: float, omega_radps: float, robot: RobotConfig) -> tuple[float, float]:
    """(omega_r, omega_l) wheel angular speeds in rad/s, eq. 2-6 and 2-7."""
    two_r = 2.0 * robot.wheel_radius_m
    omega_r = (2.0 * v_mps + omega_radps * robot.axle_length_m) / two_r  # eq. 2-6
    omega_l = (2.0 * v_mps - omega_radps * robot.axle_length_m) / two_r  # eq. 2-7
    return omega_r, omega_l


def body_speeds(omega_r: float, omega_l: float, robot: RobotConfig) -> tuple[float, float]:
    """(v, omega) from wheel angular speeds, eq. 2-4 and 2-5."""
    v = robot.wheel_radius_m / 2.0 * (omega_r + omega_l)  # eq. 2-4
    omega = robot.wheel_radius_m / robot.axle_length_m * (omega_r - omega_l)  # eq. 2-5
    return v, omega


def limit_command(v_mps: float, omega_radps: float, robot: RobotConfig) -> tuple[float, float]:
    """The nearest (v, omega) the P3-DX can do, keeping the path's curvature.

    Both wheels are scaled by one factor so that neither exceeds the wheel
    speed that gives 1.2 m/s (Table 4-1), then omega is capped at 300 deg/s;
    scaling both together keeps v/omega, so the robot follows the same arc,
    only slower.
    """
    if not (math.isfinite(v_mps) and math.isfinite(omega_radps)):
        return 0.0, 0.0
    omega_r, omega_l = wheel_speeds(v_mps, omega_radps, robot)
    worst = max(abs(omega_r), abs(omega_l)) / robot.max_wheel_speed_radps
    worst = max(worst, abs(omega_radps) / robot.max_turn_rate_radps)
    if worst > 1.0:
        return v_mps / worst, omega_radps / worst
    return v_mps, omega_radps
