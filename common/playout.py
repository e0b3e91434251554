"""A playout buffer for one received wave stream (issue 14): an ordered, lossless link made exact.

The reconstruction may credit a tick without a sample as a sample the sender's deadband
withheld (eq. 3-13, `credit_unsent`) only where a missing sample cannot be a late or lost
one: on an exact link (a constant delay). A real link that loses nothing (TCP) still
delays unevenly and bunches, so without this the receiver credits nothing, its hold
decays with its energy budget, and both waves leave their bands about four times as
often as on the exact link (map 2 VFH+ at 200 ms: 93 and 91 wave samples against 25
and 9, BENCHMARKS.md "The playout").

The buffer plays sender tick s at receiver tick s + offset: one receiver tick per sender
tick, as on a constant delay, whatever the link's jitter within `margin_ticks`. The
offset is taken from the first sample (its arrival plus the margin) and moved only when
the link moves: later when a sample arrives after its tick (counted in `late`; the offset
is taken from it anew, the margin a tick wider, up to MAX_MARGIN_S), earlier when one arrives more than the margin
early with nothing queued (a delay stepped down). Ticks, not clock times: a sender's
tick stamps jitter with its loop, its tick numbers do not.

What it costs: `margin_ticks` of delay on the wave (one tick at 20 Hz), and, for each
late sample, the credit its receiver took for the ticks it was in flight (at most
lb^2/2 dt a tick, eq. 3-13): the observers of both channels report it (E >= 0 is
then not guaranteed to the last millijoule; BENCHMARKS.md "The playout" measures it).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

from .config import Config
from .deadband import Deadband
from .ports import FrameInbox
from .wire import WaveMsg

MAX_MARGIN_S = 0.25  # lateness widens the margin up to this: beyond it a delay stepped, no jitter


@dataclass(frozen=True)
class Playout:
    margin_ticks: int  # the jitter the link may have before a sample is late, in receiver ticks
    max_margin_ticks: int  # how far lateness may widen it
    epoch: int | None = None  # the sender's run the offset belongs to
    offset: int | None = None  # receiver tick - sender tick at which a sample is played
    queue: tuple[WaveMsg, ...] = ()  # arrived, not yet played, in sender-tick order
    late: int = 0  # samples that arrived after their tick
    bunched: int = 0  # samples dropped because a newer one was due at the same tick
    ended: bool = False  # a frame went missing: the link is not lossless, the buffer is not used

    def arrive(self, msg: WaveMsg, k: int) -> Playout:
        """A sample accepted at receiver tick k."""
        queue, offset = self.queue, self.offset
        if msg.epoch != self.epoch:  # a restarted sender counts its ticks from 0 again
            queue, offset = (), None
        if offset is None:
            offset = k + self.margin_ticks - msg.tick
        late, margin = self.late, self.margin_ticks
        if msg.tick + offset < k:  # late: the offset taken from it anew, with a tick more of margin
            late, margin = late + 1, min(margin + 1, self.max_margin_ticks)
            offset = k + margin - msg.tick
        elif msg.tick + offset > k + margin and not queue:  # the link got faster (a delay stepped down)
            offset = k + margin - msg.tick
        return replace(self, epoch=msg.epoch, offset=offset, queue=(*queue, msg), late=late, margin_ticks=margin)

    def release(self, k: int) -> tuple[WaveMsg | None, Playout]:
        """The sample to play at receiver tick k (None: none is due: a withheld one)."""
        if self.offset is None:
            return None, self
        due = [m for m in self.queue if m.tick + self.offset <= k]
        if not due:
            return None, self
        return due[-1], replace(self, queue=self.queue[len(due) :], bunched=self.bunched + len(due) - 1)

    def end(self) -> tuple[WaveMsg | None, Playout]:
        """Everything queued, now (the newest), and the buffer no longer used."""
        return (self.queue[-1] if self.queue else None), replace(self, queue=(), ended=True)

    def report(self) -> dict[str, object]:
        """For the summary: the margin, the late and bunched samples, whether it ended."""
        return {
            "used": True,
            "margin_ticks": self.margin_ticks,
            "late": self.late,
            "bunched": self.bunched,
            "ended": self.ended,
        }


UNUSED = {"used": False, "margin_ticks": 0, "late": 0, "bunched": 0, "ended": False}  # no playout's report


def margin_ticks(playout_s: float, rate_hz: float) -> int:
    """The margin in ticks: at least one (a frame that arrives a little after its tick on a
    link of constant delay would otherwise be late)."""
    return max(1, math.ceil(playout_s * rate_hz - 1e-9))


def playout_for(cfg: Config, band: Deadband, exact_link: bool, ordered_link: bool) -> Playout | None:
    """The buffer a receiver of a wave coded with `band` uses: on an ordered link that is not
    exact, unless configured off (transport.playout_s = 0) or nothing is withheld (no band:
    there is nothing to credit, and the margin would only add delay). Its margin: playout_s
    and three standard deviations of the jitter the link is configured with (a relay's, a
    simulated link's), in whole ticks."""
    playout_s, rate = cfg.transport.playout_s, cfg.session.rate_hz
    if exact_link or not ordered_link or playout_s <= 0.0 or band.kind == "none":
        return None
    margin = margin_ticks(playout_s + 3.0 * cfg.link.jitter_ms / 1000.0, rate)
    return Playout(margin, max(margin, margin_ticks(MAX_MARGIN_S, rate)))


def played(
    playout: Playout | None, inbox: FrameInbox, newest: WaveMsg | None, k: int
) -> tuple[WaveMsg | None, Playout | None, bool]:
    """The sample receiver tick k plays, the buffer after it, and whether the buffer ended
    now. Without a buffer, or once it ended: the newest arrived (`newest`). Once a frame of
    the sender went missing (`inbox.gaps`) the link is not lossless: the buffer ends, what
    it held plays now, and the receiver must credit nothing from then on (one line in
    `inbox.notes`)."""
    if playout is None or playout.ended:
        return newest, playout, False
    for msg in inbox.waves:
        playout = playout.arrive(msg, k)
    if inbox.gaps:
        inbox.notes.append(NO_CREDIT_NOTE)
        return (*playout.end(), True)
    sample, playout = playout.release(k)
    return sample, playout, False


NO_CREDIT_NOTE = (
    "the link lost a frame: the wave's playout ends and the reconstruction credits no withheld "
    "sample from now on (transport.playout_s)"
)
