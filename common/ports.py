"""Message ports of a node: the link it is given, one inbox and one outbox per direction.

A node (slave.node, master.node) receives and sends bytes only through a
`Link`; the driver decides what the link is (a delay line on virtual time,
Zenoh on the wall clock). Each tick a node sends at most one frame on its
direction's key (`m2s_frame` -> telehaptic/<session>/m2s/frame), carrying the
streams that have something to send. The stream names have one spelling, the
summary's (docs/contract.md).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Protocol

from .config import Config
from .errors import WireError
from .watchdog import Lateness
from .wire import M2S, S2M, CmdMsg, Frame, GuideMsg, Message, SeqGuard, WaveMsg, decode_frame, encode_frame, part_bytes

# Before the first frame the link's delay and the clocks' offset are unknown: only a stamp
# more than an hour ahead of the receiver's clock (2**63 - 1 ns, say) is refused then.
FIRST_FUTURE_NS = 3600 * 10**9

M2S_WAVE, M2S_CMD, S2M_WAVE, S2M_GUIDE = "m2s_wave", "m2s_cmd", "s2m_wave", "s2m_guide"
STREAMS = (M2S_WAVE, M2S_CMD, S2M_WAVE, S2M_GUIDE)
M2S_FRAME, S2M_FRAME = "m2s_frame", "s2m_frame"  # the link's keys: one frame per direction
FRAMES = (M2S_FRAME, S2M_FRAME)
SENDS = {"master": (M2S_FRAME,), "slave": (S2M_FRAME,)}
DIRECTION = {M2S_FRAME: M2S, S2M_FRAME: S2M}
STREAMS_OF = {M2S: {M2S_WAVE: WaveMsg, M2S_CMD: CmdMsg}, S2M: {S2M_WAVE: WaveMsg, S2M_GUIDE: GuideMsg}}


def stream_of(direction: str, msg: Message) -> str:
    """The stream a frame's part belongs to."""
    return f"{direction}_{'wave' if isinstance(msg, WaveMsg) else 'cmd' if isinstance(msg, CmdMsg) else 'guide'}"


class Link(Protocol):
    """One side's end of the link."""

    @property
    def exact(self) -> bool:
        """A constant delay that loses, reorders and bunches nothing, so that a tick
        without a sample is a sample withheld by the sender's deadband (the
        reconstruction may credit it; eq. 3-13)."""
        ...

    def send(self, key: str, data: bytes) -> None: ...

    def drain(self, key: str) -> list[bytes]: ...


@dataclass(frozen=True)
class Limits:
    """What no real sender's frame goes beyond (issue 15): a frame past them is refused and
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


@dataclass
class FrameInbox:
    """One direction's receiver: decodes untrusted frames, refuses those beyond the
    physical limits, drops stale and replayed ones (one SeqGuard on the frame), counts
    both, and keeps each stream's newest part."""

    direction: str
    guard: SeqGuard = field(default_factory=SeqGuard)
    limits: Limits | None = None
    book: EnergyBook | None = None
    lateness: Lateness = field(default_factory=Lateness)
    accepted: int = 0
    rejected: int = 0
    future: int = 0  # of the rejected: stamped ahead of the present (a forged or skewed clock)

    @classmethod
    def since(cls, direction: str, start_ns: int, limits: Limits | None = None) -> FrameInbox:
        """An inbox that refuses anything sent before start_ns (its process's start)."""
        return cls(direction, SeqGuard(min_time_ns=start_ns), limits)

    def take(self, payloads: list[bytes], now_ns: int = 0) -> dict[str, Message]:
        """The newest part of each stream among the frames accepted (streams with none absent)."""
        newest: dict[str, Message] = {}
        for data in payloads:
            try:
                frame = decode_frame(data, self.direction)
                self._not_from_the_future(frame, now_ns)
                frame, book = self._within_limits(frame, now_ns)
                self.guard = self.guard.accept(frame)
            except WireError:
                self.rejected += 1
                continue
            self.book = book
            if self.limits is not None:
                self.lateness = self.lateness.seen(frame.time_ns, now_ns, self.limits.late_ns)
            self.accepted += 1
            for msg in frame.parts:
                newest[stream_of(self.direction, msg)] = msg
        return newest

    def _not_from_the_future(self, frame: Frame, now_ns: int) -> None:
        """A frame stamped ahead of the present (the receiver's clock, shifted by the link's
        fastest arrival - send time) by more than the tolerance is forged or from a clock
        that stepped: refused, counted, so that it can neither take the sequence guard's
        epoch nor make every real frame after it look like a replay (issue 15 finding 3)."""
        lim = self.limits
        if lim is None:
            return
        ahead_ns = frame.time_ns - now_ns  # before any frame: against the clock itself
        if self.lateness.least_ns is not None:
            ahead_ns += self.lateness.least_ns
        if ahead_ns > (lim.future_ns if self.lateness.least_ns is not None else FIRST_FUTURE_NS):
            self.future += 1
            raise WireError(f"stamped {ahead_ns / 1e9:.3g} s ahead of the present")

    def _within_limits(self, frame: Frame, now_ns: int) -> tuple[Frame, EnergyBook | None]:
        lim = self.limits
        if lim is None:
            return frame, self.book
        cmd, guide, wave = frame.part(CmdMsg), frame.part(GuideMsg), frame.part(WaveMsg)
        if cmd is not None and abs(cmd.omega_radps) > lim.omega_abs_radps:
            raise WireError(f"omega {cmd.omega_radps:g} rad/s beyond {lim.omega_abs_radps:g}")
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


@dataclass
class Tally:
    """One stream's counts: the values offered, the values sent and the bytes of its parts
    (the summary's `samples`, `sent`, `message_bps`)."""

    samples: int = 0
    sent: int = 0
    message_bytes: int = 0

    def as_tuple(self) -> tuple[int, int, int]:
        return self.samples, self.sent, self.message_bytes


@dataclass
class FrameOutbox:
    """One direction's sender: frames the tick's parts (none: nothing is sent), numbers
    the frames, counts them and each stream's values and bytes."""

    direction: str
    epoch: int
    seq: int = 0
    frames: int = 0
    frame_bytes: int = 0
    tallies: dict[str, Tally] = field(default_factory=dict)

    def __post_init__(self) -> None:
        self.tallies = {s: Tally() for s in STREAMS_OF[self.direction]}

    def offer(self, tick: int, time_ns: int, parts: dict[str, tuple[Message | None, int, bool]]) -> bytes | None:
        """`parts`: stream -> (message or None, values it carries, offered this tick). A coded
        stream (the waves) is offered its values every tick, sent or not; the others when due."""
        carried = []
        for stream, (msg, values, offered) in parts.items():
            tally = self.tallies[stream]
            if offered or msg is not None:
                tally.samples += values
            if msg is not None:
                tally.sent += values
                tally.message_bytes += part_bytes(msg)
                carried.append(msg)
        if not carried:
            return None
        self.seq += 1
        data = encode_frame(Frame(self.direction, self.epoch, self.seq, tick, time_ns, tuple(carried)))
        self.frames += 1
        self.frame_bytes += len(data)
        return data

    def report(self) -> dict[str, int]:
        return {"frames": self.frames, "bytes": self.frame_bytes}
