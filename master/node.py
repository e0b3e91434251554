"""The master node: the operator side's whole tick, the same in a simulated and a
distributed session (docs/design.md "One control tick").

Each tick: drain and guard what the link delivered, run the master step with
the operator under the feedback watchdog, decide what to send (the wave's
deadband coder and refresh, the command at cmd_rate_hz, held while the
operator is blind), frame, encode, count and send it, and update the
streaming observers (the backward channel's energy, the felt-force error).
No clock, thread or I/O inside: the time and the `Link` are passed in.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Any

from telehaptic.common.config import Config
from telehaptic.common.deadband import CoderState, Deadband, band_for, code
from telehaptic.common.echo import Residual, residual
from telehaptic.common.echoes import EchoSender, clock_report
from telehaptic.common.inbox import FrameInbox, Limits
from telehaptic.common.metrics import FORCE_JND_N, RunningRms
from telehaptic.common.playout import UNUSED, played, playout_for
from telehaptic.common.ports import M2S_CMD, M2S_FRAME, M2S_WAVE, S2M_FRAME, S2M_GUIDE, S2M_WAVE, FrameOutbox, Link
from telehaptic.common.reconstruction import ArrivalObserver
from telehaptic.common.watchdog import StopLog, watchdog_scale
from telehaptic.common.wire import M2S, S2M, CmdMsg, GuideMsg, Message, WaveMsg

from .echo import ForwardMirror
from .operators import HandInput, Operator
from .step import MasterOutput, MasterParams, initial_state, master_step


@dataclass(frozen=True)
class MasterTick:
    step: MasterOutput
    operator_scale: float  # 1 fresh guidance (commands sent), below 1 blind (commands held)
    sent_wave: bool


@dataclass
class MasterNode:
    cfg: Config
    epoch: int
    operator: Operator
    exact_link: bool
    start_ns: int = 0
    handshake: bool = False  # two clocks (a distributed session): common.inbox.FrameInbox
    params: MasterParams = field(init=False)
    inbox: FrameInbox = field(init=False)
    outbox: FrameOutbox = field(init=False)

    def __post_init__(self) -> None:
        rate = self.cfg.session.rate_hz
        # the band the slave codes v_s with (for the reconstruction), and ours on u_m
        self.band = band_for(self.cfg.deadband, M2S_WAVE)
        received = band_for(self.cfg.deadband, S2M_WAVE)
        # not exact: the playout credits a withheld tick once it is proven (common/playout.py)
        self.playout = playout_for(self.cfg, S2M, received, self.exact_link)
        self.params = MasterParams(self.cfg, 1.0 / rate, received, self.operator, self.exact_link)
        self.state = initial_state(self.params)
        self.inbox = FrameInbox.since(S2M, self.start_ns, Limits.of(self.cfg), self.handshake)
        self.echoes = EchoSender(self.epoch, int(self.cfg.transport.clock_refresh_s * 1e9))
        self.outbox = FrameOutbox(M2S, self.epoch)
        self.refresh_ticks = self.cfg.transport.refresh_ticks(rate, self.exact_link)
        self.cmd_divider = self.cfg.session.cmd_divider()
        # the command's coder (deadband.omega_radps; 0: every command tick) and its heartbeat
        self.cmd_band = Deadband("constant", delta=self.cfg.deadband.omega_radps)
        self.cmd_heartbeat = max(1, int(self.cfg.transport.heartbeat_s * rate / self.cmd_divider))
        self.cmd_coder = CoderState()
        self.released_sent = False  # whether the last command sent said the hand let go
        self.coder = CoderState()
        # deadband.predict "echo": the slave's u_s as our samples make it, and the last backward
        # sample with the tick it came at: v_s predicted from both (common/echo.py)
        self.predict = self.cfg.deadband.predict == "echo"
        self.mirror = ForwardMirror(self.band, 1.0 / rate, self.cfg.reconstruction.strategy)
        self.residual: tuple[Residual, int, int] | None = None  # the sample, its tick, ours then
        self.energy_sent_j = 0.0  # sum of u_m^2/2 dt: the forward wave's input energy
        self.last_guide_ns: int | None = None  # when the newest guidance would have arrived on time
        self.felt_force_s = 0.0  # F_s as the latest guidance reported it (tau ago)
        self.backward = ArrivalObserver()  # the backward channel, observed where it ends
        self.transparency = RunningRms()  # F_m(t) - F_s(t - tau)
        self.within_jnd_ticks = 0  # ticks with |F_m(t) - F_s(t - tau)| <= the force JND
        self.blind = StopLog()
        self.k = 0

    def tick(self, now_ns: int, link: Link, hand: HandInput | None = None) -> MasterTick:
        """One tick; `hand`: a person's input this tick (master.operators.Person)."""
        got = self.inbox.take(link.drain(S2M_FRAME), now_ns)
        guide_in = got.get(S2M_GUIDE)
        newest = got.get(S2M_WAVE)
        assert newest is None or isinstance(newest, WaveMsg)
        wave_in, proven, self.playout = played(self.playout, self.inbox.arrivals, newest, self.k)
        # withheld ticks the playout proved (common/playout.py): eq. 3-13's credit, at the hold. Not
        # with the echo: our copy of the slave's u_s may be wrong on such a link (a lost or late
        # forward frame), and then its band judged against another prediction than ours; the
        # energy left bounds what we output (common/echo.py)
        if proven and self.predict and self.playout is not None:
            self.playout = self.playout.uncredited(proven)
        elif proven:
            recon = self.state.recon.credited(proven, self.params.band, self.params.dt_s)
            self.state = replace(self.state, recon=recon)
        assert wave_in is None or isinstance(wave_in, WaveMsg)
        assert guide_in is None or isinstance(guide_in, GuideMsg)
        t = self.cfg.transport
        if guide_in is not None:  # its age on the clock, not on when it was drained (Lateness)
            self.last_guide_ns = self.inbox.lateness.freshest_ns(self.last_guide_ns, guide_in.time_ns)
            self.felt_force_s = guide_in.force_s
        age = None if self.last_guide_ns is None else (now_ns - self.last_guide_ns) / 1e9
        scale = watchdog_scale(age, t.watchdog_s, t.watchdog_ramp_s)  # feedback watchdog: blind -> let go
        predicted = self._predicted(wave_in)
        out, self.state = master_step(self.state, self.params, wave_in, guide_in, scale, hand, predicted)
        if wave_in is not None:
            self.backward = self.backward.arrival(self.state.recon.energy_in_j, self.state.recon.energy_out_j)
        self.transparency.add(out.force_m - self.felt_force_s)
        self.within_jnd_ticks += abs(out.force_m - self.felt_force_s) <= FORCE_JND_N
        sent_wave = self._send(now_ns, link, out, scale, hand == HandInput())
        if self.last_guide_ns is not None:  # waiting for the first guidance is not blindness
            self.blind.tick(self.k, scale)
        self.k += 1
        return MasterTick(out, scale, sent_wave)

    def _predicted(self, wave_in: WaveMsg | None) -> float | None:
        """deadband.predict "echo": v_s for a tick without a sample (None: the hold)."""
        if not self.predict:
            return None
        if wave_in is not None:
            ref = wave_in.ref_tick
            self.residual = (residual(ref, self.mirror.u_s(ref), wave_in.values[0]), wave_in.tick, self.k)
            if ref is not None:
                self.mirror.forget_before(ref)
            return None
        if self.residual is None:
            return None
        last, sample_tick, at_k = self.residual
        # the slave's tick this one plays: the playout's (slave tick s at ours s + offset), else
        # one a tick on an exact link
        if self.playout is not None and self.playout.offset is not None:
            slave_tick = self.k - self.playout.offset
        else:
            slave_tick = sample_tick + self.k - at_k
        ref = None if last.ref_tick is None else last.ref_tick + slave_tick - sample_tick
        return last.predict(self.mirror.u_s(ref))

    def _send(self, now_ns: int, link: Link, out: MasterOutput, scale: float, released: bool) -> bool:
        send, self.coder = code(self.coder, out.u_m, self.band, self.refresh_ticks)
        self.energy_sent_j += 0.5 * out.u_m * out.u_m * self.params.dt_s
        wave_msg = cmd_msg = None
        if send:  # the frame's header (epoch, seq, tick, time) is the outbox's
            wave_msg = WaveMsg(self.epoch, 0, self.k, now_ns, (out.u_m,), self.energy_sent_j)
        if self.predict:
            self.mirror.offered(self.k, None if wave_msg is None else (out.u_m, self.energy_sent_j))
        # The command is also the slave's keep-alive: once the guidance is stale the master
        # holds it (while its operator lets go over the ramp), so that the slave's own
        # watchdog stops the robot: an s2m outage stops it too.
        # With deadband.omega_radps the command goes when omega_m left its band around the last
        # one sent, else as a heartbeat; after a hold the first command goes at once.
        # A person's hand off the wheel (the dead-man let go, a quit) goes as `released` (protocol
        # 7): the robot stops on its side at once, not a round trip after the wheel's rest
        # comes back through the wave (2.9 s at 200 ms before); the change is sent at once.
        due = self.k % self.cmd_divider == 0 and scale == 1.0
        if scale < 1.0 or released != self.released_sent:
            self.cmd_coder = replace(self.cmd_coder, last_sent=None)
        if due:  # a coded command also rides on a wave frame that leaves anyway: bytes, not a packet
            offset = None if released else out.heading_offset_rad
            value = 0.0 if released else out.omega_radps if offset is None else offset
            send_cmd, self.cmd_coder = code(self.cmd_coder, value, self.cmd_band, self.cmd_heartbeat, send)
            if send_cmd:
                cmd_msg = CmdMsg(self.epoch, 0, self.k, now_ns, out.omega_radps, offset, released)
                self.released_sent = released
        echo, alone = self.echoes.plan(self.inbox, now_ns) if self.handshake else (None, False)
        parts: dict[str, tuple[Message | None, int, bool]] = {M2S_WAVE: (wave_msg, 1, True), M2S_CMD: (cmd_msg, 1, due)}
        data = self.outbox.offer(self.k, now_ns, parts, echo, alone)
        if data is not None:
            link.send(M2S_FRAME, data)
            if echo is not None:
                self.echoes.sent(echo, now_ns)
        return wave_msg is not None

    def refused(self) -> bool:
        """The slave's frames say it accepts another master's epoch (a second master is
        refused; common.inbox.FrameInbox)."""
        named = self.inbox.heard_accepts
        return self.handshake and named is not None and named != self.epoch

    def report(self) -> dict[str, Any]:
        dt = self.params.dt_s
        return {
            "tally": {s: list(t.as_tuple()) for s, t in self.outbox.tallies.items()},
            # a refused frame counts on each stream it would have carried
            "rejected": {S2M_WAVE: self.inbox.rejected, S2M_GUIDE: self.inbox.rejected},
            "frames": {"sent": self.outbox.report(), "rejected": self.inbox.rejected},
            "blind_s": self.blind.held_ticks * dt,
            "late_frames": self.inbox.lateness.late,
            "playout": UNUSED if self.playout is None else self.playout.report(),
            "future_frames": self.inbox.future,
            "clock": clock_report(self.inbox),
            "backward_min_j": self.backward.min_j,
            "backward_arrivals": self.backward.arrivals,
            "transparency_rmse_n": self.transparency.value,
            "transparency_ticks": self.transparency.n,
            "within_jnd_ticks": self.within_jnd_ticks,
            "passive_ticks": self.state.recon.passive_ticks,
        }
