"""The slave node: the robot side's whole tick, the same in a simulated and a
distributed session (docs/design.md "One control tick").

Each tick: drain and guard what the link delivered, run the slave step under
the command watchdog, decide what to send (the deadband coder, the wave
refresh on links that may lose samples, the guidance at each perception),
frame, encode, count and send it, and update the streaming observers. The
time is passed in; the node reads no clock, starts no thread, does no I/O
but through the `Link` it is given. The robot's world (sensing, motion) is
the driver's.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from telehaptic.common.angles import angle_diff
from telehaptic.common.config import Config
from telehaptic.common.deadband import CoderState, band_for, code, force_band
from telehaptic.common.echo import Residual, residual
from telehaptic.common.echoes import EchoSender, clock_report
from telehaptic.common.inbox import FrameInbox, Limits
from telehaptic.common.kinematics import Pose
from telehaptic.common.playout import UNUSED, played, playout_for
from telehaptic.common.ports import M2S_CMD, M2S_FRAME, M2S_WAVE, S2M_FRAME, S2M_GUIDE, S2M_WAVE, FrameOutbox, Link
from telehaptic.common.reconstruction import ArrivalObserver
from telehaptic.common.watchdog import StopLog, watchdog_scale
from telehaptic.common.wire import M2S, S2M, CmdMsg, GuideMsg, Message, WaveMsg

from .step import Perception, SlaveOutput, SlaveParams, initial_state, slave_step


@dataclass(frozen=True)
class SlaveTick:
    """What one tick decided: the robot's command after the watchdog, and the step's values."""

    v_mps: float
    omega_radps: float
    command_scale: float  # 1 fresh commands, 0 stopped (watchdog or no master)
    step: SlaveOutput
    sent_wave: bool


@dataclass
class SlaveNode:
    cfg: Config
    algorithm: str
    goal: tuple[float, float, float]
    world_size_m: tuple[float, float]
    epoch: int
    exact_link: bool
    start_ns: int = 0  # nothing sent before this is acted on
    handshake: bool = False  # two clocks (a distributed session): common.inbox.FrameInbox
    params: SlaveParams = field(init=False)
    inbox: FrameInbox = field(init=False)
    outbox: FrameOutbox = field(init=False)

    def __post_init__(self) -> None:
        rate = self.cfg.session.rate_hz
        # the band the master codes u_m with (for the reconstruction), and ours on v_s
        received = band_for(self.cfg.deadband, M2S_WAVE)
        self.band = band_for(self.cfg.deadband, S2M_WAVE)
        # deadband.signal: the band judges v_s ("wave"), holds F_s at the port ("force"),
        # or judges F_s to gate the sending of v_s ("force_gate")
        self.signal = self.cfg.deadband.signal
        on_force = force_band(self.cfg.deadband)
        self.gate_band = on_force if self.signal == "force_gate" else None
        held = on_force if self.signal == "force" else None
        # not exact: the playout credits a withheld tick once it is proven (common/playout.py)
        self.playout = playout_for(self.cfg, M2S, received, self.exact_link)
        self.params = SlaveParams(
            self.cfg, self.algorithm, self.goal, self.world_size_m, 1.0 / rate, received, self.exact_link, held
        )
        self.state = initial_state(self.params)
        self.inbox = FrameInbox.since(M2S, self.start_ns, Limits.of(self.cfg), self.handshake)
        self.echoes = EchoSender(self.epoch, int(self.cfg.transport.clock_refresh_s * 1e9))
        self.outbox = FrameOutbox(S2M, self.epoch)
        # A link that may lose samples: refresh the wave so the receiver gets the energy back.
        self.refresh_ticks = self.cfg.transport.refresh_ticks(rate, self.exact_link)
        self.coder = CoderState()
        # deadband.predict "echo": our last backward sample and what it took from the echo of
        # u_s: the band judges v_s against the master's prediction of it (common/echo.py)
        self.predict = self.cfg.deadband.predict == "echo"
        self.residual: Residual | None = None
        # the guidance's event rule (deadband.guide_heading_deg; 0: every perception) and heartbeat
        self.guide_heartbeat = max(1, int(self.cfg.transport.heartbeat_s * rate))
        self.guide_last: tuple[int, float, float, float] | None = None  # state, cap, heading error, F_s
        self.guide_sent_k = 0
        self.energy_sent_j = 0.0  # sum of v_s^2/2 dt: the backward wave's input energy
        self.last_cmd_ns: int | None = None  # when the newest command would have arrived on time
        self.first_cmd_sent_ns: int | None = None
        self.released_ns: int | None = None  # since when a person's hand is off the wheel (protocol 7)
        self.forward = ArrivalObserver()  # the forward channel, observed where it ends
        self.stops = StopLog()
        self.heard: tuple[int, int, int] | None = None  # the newest master frame: epoch, its tick, ours
        self.pose_cmd_tick: int | None = None  # the newest master tick the pose has integrated
        self.k = 0

    def command_age_s(self, now_ns: int) -> float | None:
        return None if self.last_cmd_ns is None else (now_ns - self.last_cmd_ns) / 1e9

    def tick(
        self,
        now_ns: int,
        link: Link,
        pose: Pose,
        ranges: np.ndarray | None = None,
        perception: Perception | None = None,
        peer_present: bool = True,
    ) -> SlaveTick:
        """One tick at `now_ns` (the session clock). `peer_present`: the driver's
        transport still sees the master (a lost master stops the robot at once)."""
        # the pose integrates the commands of the ticks before this one: the master's tick of the
        # newest frame heard, plus the ticks its command has been held since (master.predictor)
        self.pose_cmd_tick = None if self.heard is None else self.heard[1] + (self.k - 1 - self.heard[2])
        got = self.inbox.take(link.drain(M2S_FRAME), now_ns)
        cmd_in = got.get(M2S_CMD)
        assert cmd_in is None or isinstance(cmd_in, CmdMsg)
        for msg in (got.get(M2S_WAVE), cmd_in):
            if msg is not None and (self.heard is None or msg.epoch != self.heard[0] or msg.tick > self.heard[1]):
                self.heard = (msg.epoch, msg.tick, self.k)
        newest = got.get(M2S_WAVE)
        assert newest is None or isinstance(newest, WaveMsg)
        wave_in, proven, self.playout = played(self.playout, self.inbox.arrivals, newest, self.k)
        if proven:  # withheld ticks the playout proved (common/playout.py): eq. 3-13's credit
            recon = self.state.recon.credited(proven, self.params.band, self.params.dt_s)
            self.state = replace(self.state, recon=recon)
        t = self.cfg.transport
        if cmd_in is not None:  # its age on the clock, not on when it was drained (Lateness)
            self.last_cmd_ns = self.inbox.lateness.freshest_ns(self.last_cmd_ns, cmd_in.time_ns)
            if self.first_cmd_sent_ns is None:
                self.first_cmd_sent_ns = cmd_in.time_ns
        scale = watchdog_scale(self.command_age_s(now_ns), t.watchdog_s, t.watchdog_ramp_s) if peer_present else 0.0
        if cmd_in is not None:  # a person let go (protocol 7): held until a command with the hand on
            if not cmd_in.released:
                self.released_ns = None
            elif self.released_ns is None:
                self.released_ns = now_ns
        drive = scale
        if self.released_ns is not None:  # the robot stops over the watchdog's ramp, as for a stale command
            drive *= watchdog_scale((now_ns - self.released_ns) / 1e9, 0.0, t.watchdog_ramp_s)
        out, self.state = slave_step(self.state, self.params, pose, ranges, wave_in, cmd_in, perception, drive)
        if wave_in is not None:
            self.forward = self.forward.arrival(self.state.recon.energy_in_j, self.state.recon.energy_out_j)
        sent_wave = self._send(now_ns, link, out)
        if self.last_cmd_ns is not None:  # waiting for the first command is not a stop
            self.stops.tick(self.k, scale)
        self.k += 1
        return SlaveTick(out.v_mps, out.omega_radps, scale, out, sent_wave)

    def _send(self, now_ns: int, link: Link, out: SlaveOutput) -> bool:
        ref_tick = None
        if self.gate_band is not None:
            send, self.coder = code(self.coder, out.force_s, self.gate_band, self.refresh_ticks)
        elif self.predict:
            predicted = None if self.residual is None else self.residual.predict(out.u_s)
            send, self.coder = code(self.coder, out.v_s, self.band, self.refresh_ticks, reference=predicted)
            if send:
                # how far the forward wave has got at this tick: the master predicts by its echo;
                # while a cap holds the speed (unsafe's stop, the rear guard, the robot's limits)
                # v_s is no echo of u_s, and no tick says "hold" (common/echo.py)
                ref_tick = None if out.v_mps != out.xdot_s else self._forward_tick()
                self.residual = residual(ref_tick, out.u_s, out.v_s)
        else:
            send, self.coder = code(self.coder, out.v_s, self.band, self.refresh_ticks)
        self.energy_sent_j += 0.5 * out.v_s * out.v_s * self.params.dt_s
        wave_msg = None
        if send:  # the frame's header (epoch, seq, tick, time) is the outbox's
            wave_msg = WaveMsg(self.epoch, 0, self.k, now_ns, (out.v_s,), self.energy_sent_j, ref_tick)
        guide_msg = None
        offered = out.perception is not None  # a fresh perception: the operator may see it
        if out.perception is not None and self._guide_due(out, riding=send):
            p, g = out.perception.pose, out.guidance
            guide_msg = GuideMsg(
                self.epoch,
                0,
                self.k,
                now_ns,
                g.gamma_rad,
                int(g.state),
                g.speed_cap_mps,
                p.x_m,
                p.y_m,
                p.phi_rad,
                out.force_s,
                self.pose_cmd_tick if self.cfg.operator.heading == "predicted" else None,
            )
        echo, alone = self.echoes.plan(self.inbox, now_ns) if self.handshake else (None, False)
        parts: dict[str, tuple[Message | None, int, bool]] = {
            S2M_WAVE: (wave_msg, 1, True),
            S2M_GUIDE: (guide_msg, 7, offered),
        }
        data = self.outbox.offer(self.k, now_ns, parts, echo, alone)
        if data is not None:
            link.send(S2M_FRAME, data)
            if echo is not None:
                self.echoes.sent(echo, now_ns)
        return wave_msg is not None

    def _forward_tick(self) -> int | None:
        """The master tick of the forward wave this tick's u_s is made of: the playout's (it plays
        master tick s at our tick s + offset), else the newest master frame plus the ticks since."""
        if self.playout is not None:
            return None if self.playout.offset is None else self.k - self.playout.offset
        return None if self.heard is None else self.heard[1] + (self.k - self.heard[2])

    def _guide_due(self, out: SlaveOutput, riding: bool) -> bool:
        """The guidance's event rule: a new state or speed cap, the heading error gamma_c - phi
        (what the operator's PD acts on, eq. 4-2) or F_s out of their bands, the heartbeat, or
        `riding`: a wave frame leaves anyway, and the guidance costs bytes there, not a packet
        (a fresh guidance also restarts the bands, so fewer frames follow)."""
        assert out.perception is not None  # the caller's: a guidance is offered at a perception
        d, g = self.cfg.deadband, out.guidance
        now = (int(g.state), g.speed_cap_mps, angle_diff(g.gamma_rad, out.perception.pose.phi_rad), out.force_s)
        last = self.guide_last
        # with operator.heading "local" the robot closes the heading loop itself and the master's
        # operator acts on no heading error: its changes are no event (VFH+'s 5-degree sectors would
        # send a guidance each), the heartbeat keeps the view's pose fresh
        steers = self.cfg.operator.heading != "local"
        due = (
            d.guide_heading_deg == 0.0
            or riding
            or last is None
            or self.k - self.guide_sent_k >= self.guide_heartbeat
            or now[:2] != last[:2]
            or (steers and abs(angle_diff(now[2], last[2])) >= math.radians(d.guide_heading_deg))
            or abs(now[3] - last[3]) >= d.guide_force_n
        )
        if due:
            self.guide_last, self.guide_sent_k = now, self.k
        return due

    def report(self, end_tick: int | None = None) -> dict[str, Any]:
        """This side's figures for the summary (JSON-ready)."""
        dt = self.params.dt_s
        intervals = self.stops.closed(self.k if end_tick is None else end_tick)
        stops_s = [(b - a) * dt for a, b in intervals]
        return {
            "tally": {s: list(t.as_tuple()) for s, t in self.outbox.tallies.items()},
            # a refused frame counts on each stream it would have carried
            "rejected": {M2S_WAVE: self.inbox.rejected, M2S_CMD: self.inbox.rejected},
            "frames": {"sent": self.outbox.report(), "rejected": self.inbox.rejected},
            "watchdog_stopped_s": self.stops.held_ticks * dt,
            "late_frames": self.inbox.lateness.late,
            "playout": UNUSED if self.playout is None else self.playout.report(),
            "future_frames": self.inbox.future,
            "clock": clock_report(self.inbox),
            "stops": {
                "count": len(stops_s),
                "longest_s": max(stops_s, default=0.0),
                "at_s": [round(a * dt, 3) for a, _ in intervals],
                "intervals_s": [[round(a * dt, 3), round(b * dt, 3)] for a, b in intervals],
            },
            "forward_min_j": self.forward.min_j,
            "forward_arrivals": self.forward.arrivals,
            "passive_ticks": self.state.recon.passive_ticks,
            "first_cmd_sent_ns": self.first_cmd_sent_ns,
            "feedback": self.feedback_tally(),
        }

    def feedback_tally(self) -> dict[str, Any]:
        """The deadband-coded feedback as the thesis counts it (section 4-2, Table 4-5): the
        force samples the band let through with deadband.signal "force", else the wave's."""
        if self.params.held_force_band is not None:
            coder = self.state.force_coder
            return {"signal": self.signal, "samples": coder.samples, "sent": coder.sent}
        samples, sent, _ = self.outbox.tallies[S2M_WAVE].as_tuple()
        return {"signal": self.signal, "samples": samples, "sent": sent}
