"""The peer's clock, measured from the frames themselves.

A frame may carry an echo (common/wire.py): the time_ns of the newest frame its
sender heard from us (t1, our clock), and how long it held it (t3 - t2, its
clock) before the frame left at t3; we receive it at t4. These are the four
stamps of NTP's on-wire exchange (RFC 5905, section 8):

  round trip   delta = (t4 - t1) - (t3 - t2)
  offset       theta = ((t2 - t1) + (t3 - t4)) / 2      (peer clock - ours)

theta is exact when the two directions are equally slow; an asymmetric delay
splits evenly between them, which no pair of unsynchronised clocks can tell
apart. As NTP's clock filter does, the sample of least round trip among the
newest few is the estimate: a sample that queued somewhere is the worst one.

An echo is ours only if t1 was stamped by this process (at or after its start,
not ahead of now) and recently: a frame captured before we started, or replayed
long after, cannot carry one. The receiving inbox accepts a new peer epoch only
once it has an echo of its own: that is the handshake.
"""

from __future__ import annotations

from dataclasses import dataclass

from .wire import Echo

SAMPLES = 8  # NTP's clock filter keeps 8
ECHO_FRESH_NS = 10 * 10**9  # an echo of a stamp older than this is not a live exchange


@dataclass(frozen=True)
class ClockSample:
    offset_ns: int  # theta: the peer's clock minus ours
    rtt_ns: int  # delta
    at_ns: int  # our clock when measured


def measure(echo: Echo, sent_ns: int, now_ns: int, start_ns: int) -> ClockSample | None:
    """The sample a frame sent at `sent_ns` (t3, the peer's clock) with `echo` gives on
    arrival at `now_ns` (t4), or None when the echo is not of a live stamp of ours."""
    t1 = echo.time_ns
    if not start_ns <= t1 <= now_ns or now_ns - t1 > ECHO_FRESH_NS or echo.hold_ns > now_ns - t1:
        return None
    t2 = sent_ns - echo.hold_ns
    return ClockSample(((t2 - t1) + (sent_ns - now_ns)) // 2, (now_ns - t1) - echo.hold_ns, now_ns)


@dataclass(frozen=True)
class PeerClock:
    """One peer epoch's clock as its echoes show it: the newest SAMPLES samples."""

    epoch: int
    samples: tuple[ClockSample, ...] = ()

    def add(self, sample: ClockSample) -> PeerClock:
        return PeerClock(self.epoch, (*self.samples, sample)[-SAMPLES:])

    @property
    def best(self) -> ClockSample:
        """The sample of least round trip (NTP's clock filter); the clock has one."""
        return min(self.samples, key=lambda s: s.rtt_ns)

    def local_ns(self, peer_ns: int) -> int:
        """A time of the peer's clock on ours."""
        return peer_ns - self.best.offset_ns


@dataclass(frozen=True)
class Heard:
    """The newest peer frame heard (in arrival order, so that one forged stamp cannot hold
    the slot): what this side's next echo carries."""

    time_ns: int  # its time_ns (the peer's clock)
    at_ns: int  # when it arrived (ours)

    def echo(self, now_ns: int, accepted_epoch: int | None) -> Echo:
        return Echo(self.time_ns, max(0, now_ns - self.at_ns), accepted_epoch)
