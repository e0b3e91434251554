"""Wave transformation with impedance matching (eq. 2-48 ... 2-50, 3-7, 3-8).

Every function works per DoF: scalars or numpy arrays alike. Forward wave
u (master to slave), backward wave v (slave to master), impedance b > 0.
"""

from __future__ import annotations

import math


def master_encode(xdot_m, force_m, b: float):
    """u_m = (F_m + b xdot_m) / sqrt(2b), eq. 3-7."""
    return (force_m + b * xdot_m) / math.sqrt(2.0 * b)


def master_decode_force(xdot_m, v_m, b: float):
    """F_m = b xdot_m - sqrt(2b) v_m: the force on the wheel, eq. 3-7 solved for F_m."""
    return b * xdot_m - math.sqrt(2.0 * b) * v_m


def slave_decode_velocity(u_s, force_s, b: float):
    """xdot_s = (sqrt(2b) u_s - F_s) / b: the velocity command, eq. 3-7 solved for xdot_s."""
    return (math.sqrt(2.0 * b) * u_s - force_s) / b


def slave_encode(xdot_s, force_s, b: float):
    """v_s = (b xdot_s - F_s) / sqrt(2b), eq. 3-7."""
    return (b * xdot_s - force_s) / math.sqrt(2.0 * b)


def wave_power(u, v):
    """P = u^2/2 - v^2/2, eq. 2-50: the power into a port from its wave pair."""
    return 0.5 * u * u - 0.5 * v * v
