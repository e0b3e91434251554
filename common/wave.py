"""Wave transformation with impedance matching (eq. 2-48 ... 2-50, 3-7, 3-8).

Every function works per DoF: scalars or numpy arrays alike. Forward wave
u (master to slave), backward wave v (slave to master), impedance b > 0.
"""

from __future__ import annotations

import math
from typing import TypeVar

import numpy as np

# a scalar or one value per DoF: the functions are the same on both
W = TypeVar("W", float, np.ndarray)


def master_encode(xdot_m: W, force_m: W, b: float) -> W:
    """u_m = (F_m + b xdot_m) / sqrt(2b), eq. 3-7."""
    return (force_m + b * xdot_m) / math.sqrt(2.0 * b)


def master_decode_force(xdot_m: W, v_m: W, b: float) -> W:
    """F_m = b xdot_m - sqrt(2b) v_m: the force on the wheel, eq. 3-7 solved for F_m."""
    return b * xdot_m - math.sqrt(2.0 * b) * v_m


def slave_decode_velocity(u_s: W, force_s: W, b: float) -> W:
    """xdot_s = (sqrt(2b) u_s - F_s) / b: the velocity command, eq. 3-7 solved for xdot_s."""
    return (math.sqrt(2.0 * b) * u_s - force_s) / b


def slave_encode(xdot_s: W, force_s: W, b: float) -> W:
    """v_s = (b xdot_s - F_s) / sqrt(2b), eq. 3-7."""
    return (b * xdot_s - force_s) / math.sqrt(2.0 * b)


def wave_power(u: W, v: W) -> W:
    """P = u^2/2 - v^2/2, eq. 2-50: the power into a port from its wave pair."""
    return 0.5 * u * u - 0.5 * v * v
