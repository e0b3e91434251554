"""Operator model: the PD autopilot (eq. 4-2, 4-3) and the 1-kg steering wheel (section 4-1-8)."""

from __future__ import annotations

import math
from dataclasses import dataclass

from .angles import angle_diff
from .config import OperatorConfig, WheelConfig


@dataclass(frozen=True)
class PdState:
    prev_phi_hat_rad: float | None = None


def pd_autopilot(
    state: PdState, gamma_rad: float, phi_hat_rad: float, dt_s: float, op: OperatorConfig
) -> tuple[float, PdState]:
    """omega = Kp e + Kd de/dt on e = gamma - phi_hat wrapped to [-pi, pi), eq. 4-2.

    The derivative is taken on the measurement (de/dt = -dphi_hat/dt), which
    equals eq. 4-2 while gamma_c holds and avoids the derivative kick when
    gamma_c jumps between automaton states (Kd/dt times the jump: 12 rad/s
    for a jump of pi at 20 Hz). The first step has no derivative.
    """
    error = angle_diff(gamma_rad, phi_hat_rad)
    if state.prev_phi_hat_rad is None:
        d_error = 0.0
    else:
        d_error = -angle_diff(phi_hat_rad, state.prev_phi_hat_rad) / dt_s
    return op.kp * error + op.kd * d_error, PdState(phi_hat_rad)


def hand_force(v_ref_mps: float, wheel_velocity_mps: float, wheel: WheelConfig) -> float:
    """The hand pulls the wheel towards the reference speed: F_h = k (v_ref - xdot_m)."""
    return wheel.hand_gain_nspm * (v_ref_mps - wheel_velocity_mps)


def wheel_step(
    velocity_mps: float, hand_force_n: float, v_m: float, b: float, dt_s: float, wheel: WheelConfig
) -> float:
    """The wheel's velocity after one tick: m xddot_m = F_h - F_m (Fig. 4-7) with the
    wave port's force F_m = b xdot_m - sqrt(2b) v_m (eq. 3-7) taken at the new velocity.

    Backward Euler in the port's damping b: an explicit step rings at the
    Nyquist rate and grows at 20 Hz (b dt/m = 0.5 with the wave's reflection),
    while the implicit step is passive like the continuous wheel.
    """
    gain = dt_s / wheel.mass_kg
    return (velocity_mps + gain * (hand_force_n + math.sqrt(2.0 * b) * v_m)) / (1.0 + gain * b)
