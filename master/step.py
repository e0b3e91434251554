"""The master step of docs/design.md: wave in -> wheel -> operator -> wave out.

The operator acts first on what it knows at the start of the tick (its hand
force and omega_m); the wheel then moves under the hand and the port force
F_m, solved at the new velocity (see common.operator.wheel_step), and the
outgoing wave uses that same velocity, so the port's power balance holds.

Pure, like the slave step: what is sent is the node's (master.node), the
clock the driver's.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any

from telehaptic.common import wave
from telehaptic.common.angles import wrap_angle
from telehaptic.common.config import Config
from telehaptic.common.deadband import Deadband
from telehaptic.common.kinematics import limit_command
from telehaptic.common.operator import wheel_step
from telehaptic.common.reconstruction import ReconState, reconstruct
from telehaptic.common.wire import GuideMsg, WaveMsg, sample32

from .operators import HandInput, Operator
from .predictor import TurnLog


@dataclass(frozen=True)
class MasterParams:
    cfg: Config
    dt_s: float
    band: Deadband
    operator: Operator
    exact_link: bool = True  # constant delay, no loss: unsent ticks are withheld samples


@dataclass(frozen=True)
class MasterState:
    operator_state: Any
    tick: int = 0
    wheel_velocity_mps: float = 0.0
    recon: ReconState = ReconState()
    guide: GuideMsg | None = None
    turns: TurnLog = TurnLog()  # operator.heading "predicted": the commands sent (master.predictor)


@dataclass(frozen=True)
class MasterOutput:
    force_m: float
    xdot_m: float
    u_m: float
    v_m: float
    omega_radps: float
    heading_offset_rad: float | None = None  # operator.heading "local": what the command carries
    believed_pose: tuple[float, float, float] | None = None  # x, y, phi_hat_R the operator acted on


def initial_state(params: MasterParams) -> MasterState:
    return MasterState(params.operator.initial())


def master_step(
    state: MasterState,
    params: MasterParams,
    wave_in: WaveMsg | None,
    guide_in: GuideMsg | None,
    operator_scale: float = 1.0,
    hand_in: HandInput | None = None,
    predicted_v: float | None = None,
) -> tuple[MasterOutput, MasterState]:
    """One tick. `operator_scale` (the node's feedback watchdog, 1 = fresh guidance)
    scales what the operator does: a blind operator lets go of the wheel and the steering.
    `hand_in`: a person's keys or stick this tick (None for the autopilot). `predicted_v`:
    deadband.predict "echo", v_s as predicted when no sample came (common/echo.py)."""
    cfg, dt, b = params.cfg, params.dt_s, params.cfg.wave.b
    guide_msg = guide_in if guide_in is not None else state.guide
    # wave in: v_m(t) = v_s(t - tau), reconstructed when nothing arrived (eq. 3-8, 3-12 ... 3-15)
    received = (wave_in.values[0], wave_in.energy_j) if wave_in is not None else None
    v_m, recon = reconstruct(
        state.recon, received, dt, params.band, cfg.reconstruction.strategy, params.exact_link, predicted_v
    )
    seen, turns = _estimate(state, guide_msg, cfg, dt)
    act, op_state = params.operator.act(state.operator_state, seen, state.wheel_velocity_mps, dt, hand_in)
    omega, hand = act.omega_radps * operator_scale, act.hand_force_n * operator_scale
    xdot_m = wheel_step(state.wheel_velocity_mps, hand, v_m, b, dt, cfg.wheel)  # Fig. 4-7
    force_m = wave.master_decode_force(xdot_m, v_m, b)  # eq. 3-7
    u_m = sample32(wave.master_encode(xdot_m, force_m, b))  # eq. 3-7, a 32-bit sample (section 5-1-1)
    offset = None
    if cfg.operator.heading == "local":
        # the robot runs eq. 4-2 on its own heading: the autopilot's intent is the guidance
        # itself (section 4-1-4: it tracks gamma_c), an offset of 0 from it; a person's, a lean
        omega, offset = 0.0, act.heading_offset_rad * operator_scale
    believed = None if seen is None else (seen.x_m, seen.y_m, seen.phi_rad)
    out = MasterOutput(force_m, xdot_m, u_m, v_m, omega, offset, believed)
    if cfg.operator.heading == "predicted":  # the turn as the robot will make it (its caps)
        turns = turns.sent(state.tick, limit_command(xdot_m, omega, cfg.robot)[1])
    return out, MasterState(op_state, state.tick + 1, xdot_m, recon, guide_msg, turns)


def _estimate(state: MasterState, guide: GuideMsg | None, cfg: Config, dt_s: float) -> tuple[GuideMsg | None, TurnLog]:
    """The guidance as the operator acts on it: phi_hat_R of eq. 4-2 is the reported heading
    ("measured"), or that plus the turn of the commands sent after the pose's (master.predictor)."""
    if cfg.operator.heading != "predicted" or guide is None or guide.cmd_tick is None:
        return guide, state.turns
    # the heading the PD acts on; the position, carried on at the wheel's speed, is what the
    # operator's view shows (/map/operator_view): the operators act on the heading alone
    turn = state.turns.turn_after(guide.cmd_tick, state.tick, dt_s)
    pose = (guide.x_m, guide.y_m, guide.phi_rad)
    x, y, _ = state.turns.pose_after(guide.cmd_tick, state.tick, dt_s, pose, state.wheel_velocity_mps)
    seen = replace(guide, x_m=x, y_m=y, phi_rad=wrap_angle(guide.phi_rad + turn))
    return seen, state.turns.forget_until(guide.cmd_tick)
