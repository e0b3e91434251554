"""Operator models: who holds the wheel. The thesis's PD autopilot, or a person.

An operator maps what the master knows (the latest guidance from the slave,
the wheel's velocity, and for a person what their keys or stick say this
tick) to an `Act`: a steering command omega_m, a hand force on the wheel and,
with operator.heading "local", the heading intent the command carries. It is
a frozen object with its own opaque state, so that the master step stays pure
whichever operator is plugged in. A person's hand drives the same 1-kg wheel
(Fig. 4-7) as the autopilot's, so the force they feel is the thesis's F_m and
passivity and the deadband hold exactly as with the autopilot.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Protocol

from telehaptic.common.automaton import State
from telehaptic.common.config import OperatorConfig, RobotConfig, WheelConfig
from telehaptic.common.operator import PdState, hand_force, pd_autopilot
from telehaptic.common.wire import GuideMsg


@dataclass(frozen=True)
class HandInput:
    """What a person's keys or stick say this tick, each in [-1, 1]: speed (forward +)
    and turn (left, counter-clockwise, +). All zero: the hand lets go."""

    speed: float = 0.0
    turn: float = 0.0


@dataclass(frozen=True)
class Act:
    omega_radps: float  # omega_m, sent raw with operator.heading "measured" or "predicted"
    hand_force_n: float  # F_h on the wheel (Fig. 4-7)
    heading_offset_rad: float = 0.0  # "local": the course the robot steers to, off gamma_c


class Operator(Protocol):
    @property
    def name(self) -> str: ...  # operator.kind: "autopilot", "keyboard", "gamepad"

    def initial(self) -> Any: ...

    def act(
        self, state: Any, guide: GuideMsg | None, wheel_velocity_mps: float, dt_s: float, hand: HandInput | None
    ) -> tuple[Act, Any]:
        """What the operator does this tick, and its new state."""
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
    name: str = "autopilot"

    def initial(self) -> AutopilotState:
        return AutopilotState()

    def act(
        self,
        state: AutopilotState,
        guide: GuideMsg | None,
        wheel_velocity_mps: float,
        dt_s: float,
        hand: HandInput | None = None,
    ) -> tuple[Act, AutopilotState]:
        if guide is None:  # nothing heard from the robot yet: hold still
            return Act(0.0, hand_force(0.0, wheel_velocity_mps, self.wheel)), state
        pushed = hand_force(guide.speed_cap_mps, wheel_velocity_mps, self.wheel)
        if guide.state in (State.UNSAFE, State.AT_GOAL):
            # the robot has taken over (or arrived): let go of the steering
            return Act(0.0, pushed), AutopilotState(PdState(), guide.tick, 0.0)
        if guide.tick == state.guide_tick:
            return Act(state.omega_radps, pushed), state
        sample_dt = dt_s if state.guide_tick is None else max(guide.tick - state.guide_tick, 1) * dt_s
        omega, pd = pd_autopilot(state.pd, guide.gamma_rad, guide.phi_rad, sample_dt, self.pd)
        return Act(omega, pushed), AutopilotState(pd, guide.tick, omega)


@dataclass(frozen=True)
class Person:
    """A person at the wheel, through keys or a stick (`HandInput`). A full push asks for
    the speed the robot may go now, the automaton's cap v_ref that the guidance carries
    (the thesis's hand model, Fig. 4-7: F_h = k (speed v_ref - xdot_m)), through the same
    wheel and wave port as the autopilot: near an obstacle the felt force F_m pushes
    back and the wheel slows under the same push. The turn is a turn rate (omega_m =
    turn x the robot's cap) with operator.heading "measured"/"predicted", and with
    "local" a course off the robot's own guidance (turn x `max_offset_rad`: the robot
    keeps its avoidance, the person leans it). No input: the hand brings the wheel to
    rest (the dead-man rule lives where the keys are read: master.keys)."""

    wheel: WheelConfig
    robot: RobotConfig
    v_max_mps: float  # a full push before the first guidance: the automaton's v_max
    max_offset_rad: float
    name: str = "keyboard"

    def initial(self) -> None:
        return None

    def act(
        self, state: None, guide: GuideMsg | None, wheel_velocity_mps: float, dt_s: float, hand: HandInput | None
    ) -> tuple[Act, None]:
        held = hand or HandInput()
        speed, turn = max(-1.0, min(1.0, held.speed)), max(-1.0, min(1.0, held.turn))
        full = self.v_max_mps if guide is None else guide.speed_cap_mps
        pushed = hand_force(speed * full, wheel_velocity_mps, self.wheel)
        return Act(turn * self.robot.max_turn_rate_radps, pushed, turn * self.max_offset_rad), None


def make_operator(op: OperatorConfig, wheel: WheelConfig, robot: RobotConfig, v_max_mps: float) -> Operator:
    """operator.kind: the autopilot (the thesis's runs), or a person (keyboard, gamepad)."""
    if op.kind == "autopilot":
        return Autopilot(op, wheel)
    return Person(wheel, robot, v_max_mps, math.radians(op.person_offset_deg), op.kind)
