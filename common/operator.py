"""Operator model: the PD autopilot (eq. 4-2, 4-3) and the 1-kg steering wheel (section 4-1-8)."""

from __future__ import annotations

from dataclasses import dataclass

from .angles import angle_diff
from .config import OperatorConfig, WheelConfig


@dataclass(frozen=True)
class PdState:
    prev_error_rad: float | None = None


def pd_autopilot(state: PdState, gamma_rad: float, phi_hat_rad: float, dt_s: float,
                 op: OperatorConfig) -> tuple[float, PdState]:
    """omega = Kp e + Kd de/dt on e = gamma - phi_hat wrapped to [-pi, pi), eq. 4-2.

    The derivative is a backward difference of the wrapped error, itself
    wrapped, so that crossing +-pi gives no spike; the first step has none.
    """
    error = angle_diff(gamma_rad, phi_hat_rad)
    d_error = 0.0 if state.prev_error_rad is None else angle_diff(error, state.prev_error_rad) / dt_s
    return op.kp * error + op.kd * d_error, PdState(error)


def hand_force(v_ref_mps: float, wheel_velocity_mps: float, wheel: WheelConfig) -> float:
    """The hand pulls the wheel towards the reference speed: F_h = k (v_ref - xdot_m)."""
    return wheel.hand_gain_nspm * (v_ref_mps - wheel_velocity_mps)


def wheel_step(velocity_mps: float, hand_force_n: float, feedback_force_n: float, dt_s: float,
               wheel: WheelConfig) -> float:
    """m xddot_m = F_h - F_m (Fig. 4-7): the wheel's velocity after one tick."""
    return velocity_mps + (hand_force_n - feedback_force_n) * dt_s / wheel.mass_kg
