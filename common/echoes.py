"""The echo a node sends back to its peer (the handshake, the round trip), and what its
inbox knows of the peer's clock: how long the peer has not heard this side, and the
clock's report."""

from __future__ import annotations

from dataclasses import dataclass

from .inbox import FrameInbox
from .wire import Echo


@dataclass
class EchoSender:
    """When this side's frames carry an echo (common/wire.py): on every frame until the peer
    says it accepts this epoch (the handshake), a frame of its own for each newly heard peer
    frame meanwhile; after that riding on a frame at most every `refresh_ns`."""

    epoch: int
    refresh_ns: int
    sent_ns: int | None = None
    echoed_ns: int | None = None  # the peer stamp of the last echo sent

    def plan(self, inbox: FrameInbox, now_ns: int) -> tuple[Echo | None, bool]:
        """(the echo for this tick's frame or None, whether it is worth a frame of its own)."""
        echo = inbox.echo(now_ns)
        if echo is None:
            return None, False
        confirmed = inbox.peer_accepts == self.epoch
        if confirmed and self.sent_ns is not None and now_ns - self.sent_ns < self.refresh_ns:
            return None, False
        return echo, not confirmed and echo.time_ns != self.echoed_ns

    def sent(self, echo: Echo, now_ns: int) -> None:
        self.sent_ns, self.echoed_ns = now_ns, echo.time_ns


def unheard_s(inbox: FrameInbox, now_ns: int) -> float | None:
    """How long the peer has heard nothing of ours beyond the round trip: the age of our
    newest stamp its accepted frames echo, less the least round trip measured (None: no
    echo yet). Its echo rides on a frame every clock_refresh_s at most, so this is about
    that much while our frames reach it; it grows when they stop reaching it."""
    if inbox.echoed_ns is None:
        return None
    clock = inbox.clock()
    rtt_ns = 0 if clock is None else clock.best.rtt_ns
    return (now_ns - inbox.echoed_ns - rtt_ns) / 1e9


def clock_report(inbox: FrameInbox) -> dict[str, object]:
    """The summary's `clock` of one side: the peer's clock as measured, and the frames the
    handshake and the age bound refused."""
    clock = inbox.clock()
    best = None if clock is None else clock.best
    return {
        "offset_s": None if best is None else best.offset_ns / 1e9,
        "rtt_s": None if best is None else best.rtt_ns / 1e9,
        "samples": 0 if clock is None else len(clock.samples),
        "old_frames": inbox.old,
        "unsynced_frames": inbox.unsynced,
        "intruder_frames": inbox.intruders,
        "jumped_frames": inbox.jumps,
    }
