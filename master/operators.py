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

    def act(
        self, state: Any, guide: GuideMsg | None, wheel_velocity_mps: float, dt_s: float
    ) -> tuple[float, float, Any]:
        """(omega_m in rad/s, hand force on the wheel in N, new state)."""
        ...


@dataclass(frozen=True)
class AutopilotState:
    pd: PdState = PdState()
    guide_tick: int | None = None  # the slave tick of the guidance the PD last acted on
    omega_radps: float = 0.0


@dataclass(frozen=True)
class Autopilot:
    """The thesis's operator (section 4-1-4): PD on the heading error to gamma_c
    (eq. 4-2), and a hand that pushes the wheel towards v_ref, the automaton's
    speed cap (Fig. 4-7).

    The PD runs on its measurement: once per new guidance message (with the
    time between the two samples, from their ticks) and holds omega between
    them; at 20 Hz that is every tick, at a 1 kHz loop with 20 Hz perception
    every 50th, where differentiating a held heading each tick would give
    spikes.
    """

    pd: OperatorConfig
    wheel: WheelConfig

    def initial(self) -> AutopilotState:
        return AutopilotState()

    def act(
        self, state: AutopilotState, guide: GuideMsg | None, wheel_velocity_mps: float, dt_s: float
    ) -> tuple[float, float, AutopilotState]:
        if guide is None:  # nothing heard from the robot yet: hold still
            return 0.0, hand_force(0.0, wheel_velocity_mps, self.wheel), state
        hand = hand_force(guide.speed_cap_mps, wheel_velocity_mps, self.wheel)
        if guide.state in (State.UNSAFE, State.AT_GOAL):
            # the robot has taken over (or arrived): let go of the steering
            return 0.0, hand, AutopilotState(PdState(), guide.tick, 0.0)
        if guide.tick == state.guide_tick:
            return state.omega_radps, hand, state
        sample_dt = dt_s if state.guide_tick is None else max(guide.tick - state.guide_tick, 1) * dt_s
        omega, pd = pd_autopilot(state.pd, guide.gamma_rad, guide.phi_rad, sample_dt, self.pd)
        return omega, hand, AutopilotState(pd, guide.tick, omega)
