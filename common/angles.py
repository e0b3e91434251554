"""Angle helpers shared by the controllers (radians throughout)."""

import math


def wrap_angle(angle_rad: float) -> float:
    """Wrap an angle into [-pi, pi)."""
    return (angle_rad + math.pi) % (2.0 * math.pi) - math.pi


def angle_diff(a_rad: float, b_rad: float) -> float:
    """Signed smallest difference a - b, in [-pi, pi)."""
    return wrap_angle(a_rad - b_rad)
