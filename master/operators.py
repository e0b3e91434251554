"""Operator models: who holds the wheel. The autopilot now; keyboard or gamepad later.

An operator maps what the master knows (the latest guidance from the slave,
the wheel's velocity) to a steering command omega_m and a hand force on the
wheel. It is a frozen object with its own opaque state, so that the master
step stays pure whichever operator is plugged in.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Protocol

from telehaptic.common.automaton import State
from telehaptic.common.config import OperatorConfig, WheelConfig
from telehaptic.common.operator import PdState, hand_force, pd_autopilot
from telehaptic.common.wire import GuideMsg


class Operator(Protocol):
    def initial(self) -> Any: ...

    def act(self, state: Any, guide: GuideMsg | None, wheel_velocity_mps: float, dt_s: float
            ) -> tuple[float, float, Any]:
        """(omega_m in rad/s, hand force on the wheel in N, new state)."""
        ...


@dataclass(frozen=True)
class Autopilot:
    """The thesis's operator (section 4-1-4): PD on the heading error to gamma_c
    (eq. 4-2), and a hand that pushes the wheel towards v_ref, the automaton's
    speed cap (Fig. 4-7)."""

    pd: OperatorConfig
    wheel: WheelConfig

    def initial(self) -> PdState:
        return PdState()

    def act(self, state: PdState, guide: GuideMsg | None, wheel_velocity_mps: float, dt_s: float
            ) -> tuple[float, float, PdState]:
        if guide is None:                       # nothing heard from the robot yet: hold still
            return 0.0, hand_force(0.0, wheel_velocity_mps, self.wheel), state
        if guide.state in (State.UNSAFE, State.AT_GOAL):
            # the robot has taken over (or arrived): let go of the steering
            return 0.0, hand_force(guide.speed_cap_mps, wheel_velocity_mps, self.wheel), PdState()
        omega, state = pd_autopilot(state, guide.gamma_rad, guide.phi_rad, dt_s, self.pd)
        return omega, hand_force(guide.speed_cap_mps, wheel_velocity_mps, self.wheel), state
