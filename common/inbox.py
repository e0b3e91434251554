"""A node's receiving port: one direction's inbox, which decodes untrusted frames and
refuses what no real sender sends (beyond the physical limits, from the future, too old,
replayed, of an epoch without a handshake), measures the peer's clock from the echoes, and
books each sender epoch's reported energy; and the echo a node sends back."""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

from .clock import Heard, PeerClock, measure
from .config import Config
from .errors import SeqJump, WireError
from .playout import Arrival
from .ports import stream_of
from .sequence import SeqGuard
from .watchdog import Lateness
from .wire import (
    M2S,
    S2M,
    CmdMsg,
    Echo,
    Frame,
    GuideMsg,
    Message,
    WaveMsg,
    decode_frame,
)

# Before the first frame the link's delay and the clocks' offset are unknown: only a stamp
# more than an hour ahead of the receiver's clock (2**63 - 1 ns, say) is refused then.
FIRST_FUTURE_NS = 3600 * 10**9


@dataclass(frozen=True)
class Limits:
    """What no real sender's frame goes beyond: a frame past them is refused and
    counted before it can move the sequence guard or the receiver's energy account.

    A port's wave is at most (b v_max + psi) / sqrt(2b) (eq. 3-7 with the robot's top speed
    and the largest force); twice that is the limit. Energy: a sender puts at most
    wave_abs^2 / 2 a second into its channel (eq. 3-18), so a reported energy may grow no
    faster than that over the receiver's own time since the last report it accepted.
    """

    wave_abs: float
    omega_abs_radps: float  # 10x the turn rate: the PD may ask more than the robot turns
    force_abs_n: float
    speed_cap_max_mps: float
    energy_rate_w: float
    dt_s: float  # one tick: the most one frame's own sample adds is energy_rate_w * dt_s
    future_ns: int = 1_000_000_000  # transport.future_tolerance_s
    late_ns: int = 500_000_000  # a frame this much later than the fastest is late: the watchdog
    max_age_ns: int = 10**12  # transport.max_age_s: an older frame is refused (its commands are stale)
    presence_ns: int = 3_000_000_000  # transport.lease_ms: a peer heard this recently is in control

    @classmethod
    def of(cls, cfg: Config) -> Limits:
        b, psi, v = cfg.wave.b, max(cfg.prf.psi, cfg.vfh.psi), cfg.robot.max_speed_mps
        wave = 2.0 * (b * v + psi) / math.sqrt(2.0 * b)
        turn = math.radians(cfg.robot.max_turn_rate_dps)
        t = cfg.transport
        return cls(
            wave,
            10.0 * turn,
            2.0 * psi,
            2.0 * v,
            0.5 * wave * wave,
            1.0 / cfg.session.rate_hz,
            int(t.future_tolerance_s * 1e9),
            int(t.watchdog_s * 1e9),
            int(cfg.max_age_s() * 1e9),
            t.lease_ms * 1_000_000,
        )


@dataclass(frozen=True)
class EnergyBook:
    """One sender epoch's reported energy as this receiver has seen it. `baseline_j`: what
    the sender reported before its first sample this receiver got, beyond that sample's
    own energy (sent before the receiver was there, or lost); it is not credited."""

    epoch: int
    baseline_j: float
    last_j: float  # the last report accepted, less the baseline
    last_ns: int  # when (the receiver's clock)


class Unsynced(WireError):
    """A frame of a peer epoch this side has no handshake with yet."""


SENDER = {M2S: "master", S2M: "slave"}  # the role whose frames a direction carries
MAX_CLOCKS = 4  # peer epochs with a handshake kept (the one in control and newcomers)


@dataclass
class FrameInbox:
    """One direction's receiver: decodes untrusted frames, refuses those beyond the
    physical limits, those from the future and those too old (the age bound), drops stale
    and replayed ones (one SeqGuard on the frame), counts all, and keeps each stream's
    newest part.

    With `handshake` (distributed sessions: the two clocks are not one) a peer epoch is
    accepted only once one of its frames echoed a stamp of this process (common/clock.py),
    which also measures the peer's clock: ages and the future are judged on it, never on
    the raw difference of two hosts' clocks. A second epoch with a
    handshake while the one in control is still heard is a second peer: refused, counted,
    one note. Without it (a simulated session: one clock, one process) the
    offset is 0 and an epoch is accepted as SeqGuard says. `notes` collects the lines the
    driver should print (the node does no I/O)."""

    direction: str
    guard: SeqGuard = field(default_factory=SeqGuard)
    limits: Limits | None = None
    book: EnergyBook | None = None
    lateness: Lateness = field(default_factory=Lateness)
    handshake: bool = False
    start_ns: int = 0
    clocks: dict[int, PeerClock] = field(default_factory=dict)
    heard: Heard | None = None  # the newest frame heard (any epoch)
    heard_in_control: Heard | None = None  # the newest of the epoch in control
    peer_accepts: int | None = None  # the epoch the peer's newest accepted echo says it accepts
    heard_accepts: int | None = None  # the same, of any frame heard (a peer that refuses us says so)
    last_accepted_ns: int | None = None
    echoed_ns: int | None = None  # our newest stamp an accepted frame echoes: what the peer heard of us
    accepted: int = 0
    accepted_bytes: int = 0  # of the frames accepted (a person's panel: the wire's bytes per second)
    rejected: int = 0
    future: int = 0  # of the rejected: stamped ahead of the present (a forged or skewed clock)
    old: int = 0  # of the rejected: older than the age bound
    unsynced: int = 0  # frames of an epoch without a handshake (the first ones are not rejected)
    intruders: int = 0  # of the rejected: a second peer's
    jumps: int = 0  # of the rejected: a sequence further ahead than its sender could count (a forger's)
    gaps: int = 0  # accepted frames whose sequence skipped one or more of the same sender's
    arrivals: list[Arrival] = field(default_factory=list)  # the frames the last take accepted, in order
    notes: list[str] = field(default_factory=list)
    _noted_offset_ns: int | None = None
    _noted_old: bool = False
    _noted_intruders: set[int] = field(default_factory=set)

    @classmethod
    def since(cls, direction: str, start_ns: int, limits: Limits | None = None, handshake: bool = False) -> FrameInbox:
        """An inbox that refuses anything sent before start_ns (its process's start): with
        `handshake`, anything that does not echo a stamp of ours from after it."""
        guard = SeqGuard() if handshake else SeqGuard(min_time_ns=start_ns)
        return cls(direction, guard, limits, handshake=handshake, start_ns=start_ns)

    @property
    def peer(self) -> str:
        return SENDER[self.direction]

    def take(self, payloads: list[bytes], now_ns: int = 0) -> dict[str, Message]:
        """The newest part of each stream among the frames accepted (streams with none absent)."""
        newest: dict[str, Message] = {}
        self.arrivals = []
        for data in payloads:
            try:
                frame = decode_frame(data, self.direction)
                self._not_from_the_future(frame, now_ns)
                frame, book = self._within_limits(frame, now_ns)
                if self.handshake:
                    self._shake(frame, now_ns)
                self._not_too_old(frame, now_ns)
                guard = self.guard
                if self.handshake and frame.epoch != guard.epoch:
                    # the handshake let this epoch take over: its own sequence, its own clock
                    guard, self.lateness = SeqGuard(), Lateness()
                # a frame of this sender lost, or refused here: what it carried is missing
                gap = guard.epoch == frame.epoch and guard.last_seq is not None and frame.seq > guard.last_seq + 1
                self.guard = guard.accept(frame)
            except Unsynced:
                self.unsynced += 1
                self.rejected += self.guard.epoch is not None  # the first handshake is not a refusal
                continue
            except SeqJump as exc:
                self.rejected += 1
                self.jumps += 1
                if self.jumps == 1:
                    self.notes.append(f"a {self.peer} frame jumped its sequence ({exc}): refused, as are any more")
                continue
            except WireError:
                self.rejected += 1
                continue
            self.book = book
            if self.limits is not None:
                self.lateness = self.lateness.seen(frame.time_ns, now_ns, self.limits.late_ns)
            self.accepted += 1
            self.accepted_bytes += len(data)
            self.last_accepted_ns, self._noted_old = now_ns, False
            if self.handshake:
                self.heard_in_control = Heard(frame.time_ns, now_ns)
                if frame.echo is not None:
                    self.peer_accepts = frame.echo.accepted_epoch
                    self.echoed_ns = max(self.echoed_ns or 0, frame.echo.time_ns)
            self.gaps += gap
            self.arrivals.append(Arrival(frame.epoch, frame.tick, gap, frame.part(WaveMsg)))
            for msg in frame.parts:
                newest[stream_of(self.direction, msg)] = msg
        return newest

    def echo(self, now_ns: int) -> Echo | None:
        """What this side's next echo carries: the newest frame of the peer in control while
        it is heard (so that a stranger's frames cannot crowd it out), else the newest heard."""
        heard = self.heard_in_control if self._in_control(now_ns) else self.heard
        return None if heard is None else heard.echo(now_ns, self.guard.epoch)

    def clock(self) -> PeerClock | None:
        """The clock of the peer epoch in control, else the newest measured (None: none)."""
        in_control = None if self.guard.epoch is None else self.clocks.get(self.guard.epoch)
        return in_control or next(reversed(self.clocks.values()), None)

    def _in_control(self, now_ns: int) -> bool:
        lim, last = self.limits, self.last_accepted_ns
        return lim is not None and last is not None and now_ns - last <= lim.presence_ns

    def _shake(self, frame: Frame, now_ns: int) -> None:
        """Hear the frame (echoed back by this side's next frames), measure the peer's clock
        from its echo, and refuse it (Unsynced) when its epoch has no handshake yet, or
        (WireError) when it is a second peer's while the one in control is heard."""
        self.heard = Heard(frame.time_ns, now_ns)
        if frame.echo is not None:
            self.heard_accepts = frame.echo.accepted_epoch
        sample = None if frame.echo is None else measure(frame.echo, frame.time_ns, now_ns, self.start_ns)
        if sample is not None:
            clock = self.clocks.pop(frame.epoch, None) or PeerClock(frame.epoch)
            self.clocks[frame.epoch] = clock.add(sample)
            while len(self.clocks) > MAX_CLOCKS:  # the oldest newcomer goes; the one in control stays
                del self.clocks[next(e for e in self.clocks if e != self.guard.epoch)]
        if frame.epoch not in self.clocks:
            raise Unsynced(f"epoch {frame.epoch:#010x}: no handshake yet")
        in_control = self.guard.epoch
        if in_control is not None and frame.epoch != in_control and self._in_control(now_ns):
            self.intruders += 1
            if frame.epoch not in self._noted_intruders:
                self._noted_intruders.add(frame.epoch)
                self.notes.append(
                    f"a second {self.peer} (epoch {frame.epoch:#010x}) is refused: {self.peer} "
                    f"{in_control:#010x} is in control"
                )
            raise WireError("a second peer")
        if sample is not None:
            self._note_offset(self.clocks[frame.epoch])

    def _note_offset(self, clock: PeerClock) -> None:
        """One line when the peer's clock is off ours by more than the tolerance, and again
        when that offset changes by more than it (a clock that stepped)."""
        lim = self.limits
        best = clock.best
        if lim is None or abs(best.offset_ns) <= lim.future_ns:
            return
        noted = self._noted_offset_ns
        if noted is not None and abs(best.offset_ns - noted) <= lim.future_ns:
            return
        self._noted_offset_ns = best.offset_ns
        side = "ahead of" if best.offset_ns > 0 else "behind"
        self.notes.append(
            f"the {self.peer}'s clock is {abs(best.offset_ns) / 1e9:.2f} s {side} this host's (round trip "
            f"{best.rtt_ns / 1e9:.3f} s): its frames are aged on the measured offset; synchronise the "
            "clocks (NTP) to merge the recordings"
        )

    def _not_too_old(self, frame: Frame, now_ns: int) -> None:
        """A frame older than the age bound on the peer's measured clock is refused and counted:
        its commands (guidance) are stale however they got here (a slowed link, a relay told to delay)."""
        lim = self.limits
        if lim is None:
            return
        clock = self.clocks.get(frame.epoch) if self.handshake else None
        sent_ns = clock.local_ns(frame.time_ns) if clock is not None else frame.time_ns
        age_ns = now_ns - sent_ns
        if age_ns <= lim.max_age_ns:
            return
        self.old += 1
        if not self._noted_old:
            self._noted_old = True
            self.notes.append(
                f"the {self.peer}'s frames arrive {age_ns / 1e9:.2f} s old (bound {lim.max_age_ns / 1e9:g} s, "
                "transport.max_age_s): refused until they are fresh again"
            )
        raise WireError(f"{age_ns / 1e9:.3g} s old")

    def _not_from_the_future(self, frame: Frame, now_ns: int) -> None:
        """A frame stamped ahead of the present by more than the tolerance is forged or from a
        clock that stepped: refused, counted, so that it can neither take the sequence guard's
        epoch nor make every real frame after it look like a replay. The
        present: on the peer epoch's measured clock once it has a handshake, else the
        receiver's clock shifted by the link's fastest arrival - send time."""
        lim = self.limits
        if lim is None:
            return
        clock = self.clocks.get(frame.epoch) if self.handshake else None
        if clock is not None:
            ahead_ns, bound = clock.local_ns(frame.time_ns) - now_ns, lim.future_ns
        elif self.handshake:  # another host's clock, not yet measured
            ahead_ns, bound = frame.time_ns - now_ns, FIRST_FUTURE_NS
        else:
            ahead_ns = frame.time_ns - now_ns  # before any frame: against the clock itself
            if self.lateness.least_ns is not None:
                ahead_ns += self.lateness.least_ns
            bound = lim.future_ns if self.lateness.least_ns is not None else FIRST_FUTURE_NS
        if ahead_ns > bound:
            self.future += 1
            raise WireError(f"stamped {ahead_ns / 1e9:.3g} s ahead of the present")

    def _within_limits(self, frame: Frame, now_ns: int) -> tuple[Frame, EnergyBook | None]:
        lim = self.limits
        if lim is None:
            return frame, self.book
        cmd, guide, wave = frame.part(CmdMsg), frame.part(GuideMsg), frame.part(WaveMsg)
        if cmd is not None and abs(cmd.omega_radps) > lim.omega_abs_radps:
            raise WireError(f"omega {cmd.omega_radps:g} rad/s beyond {lim.omega_abs_radps:g}")
        if cmd is not None and cmd.heading_offset_rad is not None and abs(cmd.heading_offset_rad) > math.pi + 1e-6:
            raise WireError(f"heading offset {cmd.heading_offset_rad:g} rad beyond pi")
        if guide is not None and not (
            abs(guide.force_s) <= lim.force_abs_n and 0.0 <= guide.speed_cap_mps <= lim.speed_cap_max_mps
        ):
            raise WireError("guidance force or speed cap beyond the physical limits")
        if wave is None:
            return frame, self.book
        if any(abs(v) > lim.wave_abs for v in wave.values) or wave.energy_j < 0.0:
            raise WireError(f"wave beyond +-{lim.wave_abs:.3g} or a negative energy")
        own_j = sum(0.5 * v * v * lim.dt_s for v in wave.values)
        book = self.book
        if book is None or book.epoch != frame.epoch:  # a sender's first sample here
            book = EnergyBook(frame.epoch, max(0.0, wave.energy_j - own_j), 0.0, now_ns)
        energy = wave.energy_j - book.baseline_j
        rate_w = lim.energy_rate_w * len(wave.values)  # per DoF
        allowed = book.last_j + rate_w * (max(0, now_ns - book.last_ns) / 1e9 + lim.dt_s)
        if energy > allowed:
            raise WireError(f"energy {wave.energy_j:.6g} J grew faster than a sender can put in")
        book = EnergyBook(book.epoch, book.baseline_j, energy, now_ns)
        if book.baseline_j > 0.0:
            new_wave = replace(wave, energy_j=energy)
            frame = replace(frame, parts=tuple(new_wave if m is wave else m for m in frame.parts))
        return frame, book
