"""The master step of DESIGN.md: wave in -> wheel -> operator -> wave out.

The operator acts first on what it knows at the start of the tick (its hand
force and omega_m); the wheel then moves under the hand and the port force
F_m, solved at the new velocity (see common.operator.wheel_step), and the
outgoing wave uses that same velocity, so the port's power balance holds.

Pure, like the slave step: the link and the clock are the caller's.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from telehaptic.common import wave
from telehaptic.common.config import Config
from telehaptic.common.deadband import CoderState, Deadband, code
from telehaptic.common.operator import wheel_step
from telehaptic.common.reconstruction import ReconState, reconstruct
from telehaptic.common.wire import CmdMsg, GuideMsg, WaveMsg

from .operators import Operator


@dataclass(frozen=True)
class MasterParams:
    cfg: Config
    dt_s: float
    band: Deadband
    epoch: int
    operator: Operator
    exact_link: bool = True     # constant delay, no loss: unsent ticks are withheld samples
    refresh_ticks: int = 0      # > 0: also send a wave sample this many ticks after the last (real links)


@dataclass(frozen=True)
class MasterState:
    operator_state: Any
    tick: int = 0
    wheel_velocity_mps: float = 0.0
    recon: ReconState = ReconState()
    coder: CoderState = CoderState()
    energy_sent_j: float = 0.0         # sum of u_m^2/2 dt: the forward wave's input energy
    guide: GuideMsg | None = None
    wave_seq: int = 0
    cmd_seq: int = 0


@dataclass(frozen=True)
class MasterOutput:
    force_m: float
    xdot_m: float
    u_m: float
    v_m: float
    omega_radps: float
    wave_msg: WaveMsg | None
    cmd_msg: CmdMsg | None             # every cfg.session.cmd_divider() ticks


def initial_state(params: MasterParams) -> MasterState:
    return MasterState(params.operator.initial())


def master_step(state: MasterState, params: MasterParams, wave_in: WaveMsg | None,
                guide_in: GuideMsg | None, time_ns: int) -> tuple[MasterOutput, MasterState]:
    cfg, dt, b = params.cfg, params.dt_s, params.cfg.wave.b
    guide_msg = guide_in if guide_in is not None else state.guide
    # wave in: v_m(t) = v_s(t - tau), reconstructed when nothing arrived (eq. 3-8, 3-12 ... 3-15)
    received = (wave_in.values[0], wave_in.energy_j) if wave_in is not None else None
    v_m, recon = reconstruct(state.recon, received, dt, params.band, cfg.reconstruction.strategy,
                              params.exact_link)
    omega, hand, op_state = params.operator.act(state.operator_state, guide_msg, state.wheel_velocity_mps, dt)
    xdot_m = wheel_step(state.wheel_velocity_mps, hand, v_m, b, dt, cfg.wheel)     # Fig. 4-7
    force_m = wave.master_decode_force(xdot_m, v_m, b)                       # eq. 3-7
    u_m = wave.master_encode(xdot_m, force_m, b)                             # eq. 3-7
    send, coder = code(state.coder, u_m, params.band, params.refresh_ticks)
    energy_sent = state.energy_sent_j + 0.5 * u_m * u_m * dt
    wave_seq = state.wave_seq
    wave_msg = None
    if send:
        wave_seq += 1
        wave_msg = WaveMsg(params.epoch, wave_seq, state.tick, time_ns, (u_m,), energy_sent)
    cmd_seq, cmd_msg = state.cmd_seq, None
    if state.tick % cfg.session.cmd_divider() == 0:
        cmd_seq += 1
        cmd_msg = CmdMsg(params.epoch, cmd_seq, state.tick, time_ns, omega)
    out = MasterOutput(force_m, xdot_m, u_m, v_m, omega, wave_msg, cmd_msg)
    return out, MasterState(op_state, state.tick + 1, xdot_m, recon, coder, energy_sent, guide_msg,
                            wave_seq, cmd_seq)
