"""A playout buffer for one received wave stream: a link that is not exact played
as one that is, and a withheld sample credited only once it is proven withheld.

The reconstruction may credit a tick without a sample as a sample the sender's deadband
withheld (eq. 3-13): at least lb = max(0, |u*| - Delta) was put in. On an exact link (a
constant delay, no loss) a tick without a sample is one. On a real link it may be a
sample late, lost, or a tick the sender never ran (a stalled process), so without this
the receiver credits nothing, its hold decays with its energy budget, and both waves
leave their bands about twice as often as on the exact link (map 2 VFH+ at 200 ms:
91 and 93 wave samples against 36 and 53 with it, BENCHMARKS.md "The playout").

The buffer plays sender tick s at receiver tick s + offset: one receiver tick per sender
tick, as on a constant delay, whatever the link's jitter within `margin_ticks`. The
offset is taken from the first sample (its arrival plus the margin) and moved only when
the link moves: later when a sample arrives after its tick (counted in `late`; the offset
is taken from it anew, the margin a tick wider, up to MAX_MARGIN_S), earlier when one
arrives more than the margin early with nothing queued (a delay stepped down). Ticks,
not clock times: a sender's tick stamps jitter with its loop, its tick numbers do not.

The credit is proof-based. Every frame carries its sender's tick, and a frame of tick h
with no gap in the frames' sequence before it shows that every sender tick up to h ran
and that every wave sample up to h has arrived. So a played tick s without a sample is
credited once s <= h (at once when the frame of s or a later one is already here, else
when one comes), and never when a gap (a lost or refused frame) lies before its proof:
that credit is forfeited, and counted. Nor after a gap until a sample from beyond it has
played: the lost frame may have held a sample, and then the sender's band withheld the
ticks after it about that sample, not about the value held here, whose lb is then no
bound (crediting them took a UDP session at 1 s with 1 % loss below 0 J). Each sender
tick is credited at most once (`settled_tick`), and a sample settles every tick up to
its own (its cumulative energy covers them). What the receiver takes on credit is therefore always energy its
sender put in: E >= 0 holds on any link, lossy, jittered or stalled, as on the exact one.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

from .config import Config
from .deadband import Deadband
from .wire import M2S, WaveMsg

MAX_MARGIN_S = 0.25  # lateness widens the margin by up to this: beyond it a delay stepped, no jitter


@dataclass(frozen=True)
class Arrival:
    """One accepted frame of the sender, as the playout needs it."""

    epoch: int
    tick: int
    gap: bool  # one or more of the sender's frames before it are missing
    wave: WaveMsg | None


@dataclass(frozen=True)
class Playout:
    margin_ticks: int  # the jitter the link may have before a sample is late, in receiver ticks
    max_margin_ticks: int  # how far lateness may widen it
    epoch: int | None = None  # the sender's run the ticks belong to
    offset: int | None = None  # receiver tick - sender tick at which a sample is played
    queue: tuple[WaveMsg, ...] = ()  # arrived, not yet played, in sender-tick order
    seen_tick: int = -1  # the newest sender tick of any frame: the proof's horizon
    settled_tick: int = -1  # sender ticks up to this are credited, covered by a sample or forfeited
    late: int = 0  # samples that arrived after their tick
    bunched: int = 0  # samples dropped because a newer one was due at the same tick
    credited: int = 0  # ticks credited as withheld
    forfeited: int = 0  # ticks left without credit: a gap lay before their proof (or `uncredited`)
    gap_tick: int | None = None  # a gap came before the frame of this tick: no credit till a sample from it on plays

    def arrive(self, got: Arrival, k: int) -> Playout:
        """A frame accepted at receiver tick k."""
        buf = self
        if got.epoch != self.epoch:  # a restarted sender counts its ticks from 0 again, and its
            # band is about its own samples: nothing credited at the old held value
            buf = replace(self, epoch=got.epoch, offset=None, queue=(), seen_tick=-1, settled_tick=-1, gap_tick=0)
        if got.gap:  # what the missing frames held is unknown: no credit for a tick before this one
            unproven = max(0, got.tick - 1 - max(buf.settled_tick, buf.seen_tick))
            settled = max(buf.settled_tick, got.tick - 1)
            buf = replace(buf, settled_tick=settled, forfeited=buf.forfeited + unproven, gap_tick=got.tick)
        buf = replace(buf, seen_tick=max(buf.seen_tick, got.tick))
        return buf if got.wave is None else buf._queue(got.wave, k)

    def _queue(self, msg: WaveMsg, k: int) -> Playout:
        offset, late, margin = self.offset, self.late, self.margin_ticks
        if offset is None:
            offset = k + margin - msg.tick
        elif msg.tick + offset < k:  # late: the offset taken from it anew, with a tick more of margin
            late, margin = late + 1, min(margin + 1, self.max_margin_ticks)
            offset = k + margin - msg.tick  # ticks played again are not credited again (settled)
        elif msg.tick + offset > k + margin and not self.queue:  # the link got faster (a delay stepped down)
            offset = k + margin - msg.tick
        return replace(self, offset=offset, queue=(*self.queue, msg), late=late, margin_ticks=margin)

    def release(self, k: int) -> tuple[WaveMsg | None, int, Playout]:
        """What receiver tick k plays: the sample due (None: none), and how many withheld
        ticks are newly proven now (each worth lb^2/2 dt of credit at the held value).

        Every sample up to the horizon has arrived (the frames are in order and without a
        gap since the settled tick), and those up to the tick played have been played: so
        a sender tick after the settled one, up to both, had none. After a gap, until a
        sample from beyond it plays, such ticks are forfeited instead (the module's text)."""
        if self.offset is None:
            return None, 0, self
        s = k - self.offset
        due = 0
        while due < len(self.queue) and self.queue[due].tick <= s:
            due += 1
        if due:
            sample = self.queue[due - 1]
            settled = max(self.settled_tick, sample.tick)  # its cumulative energy covers them
            gap_tick = None if self.gap_tick is not None and sample.tick >= self.gap_tick else self.gap_tick
            buf = replace(
                self, queue=self.queue[due:], bunched=self.bunched + due - 1, settled_tick=settled, gap_tick=gap_tick
            )
            return sample, 0, buf
        proven = max(0, min(s, self.seen_tick) - self.settled_tick)
        if not proven:
            return None, 0, self
        if self.gap_tick is not None:  # the held value is no bound: proven withheld, not credited
            return None, 0, replace(self, settled_tick=self.settled_tick + proven, forfeited=self.forfeited + proven)
        buf = replace(self, settled_tick=self.settled_tick + proven, credited=self.credited + proven)
        return None, proven, buf

    def uncredited(self, ticks: int) -> Playout:
        """`ticks` that release() proved withheld but the receiver did not credit (its
        prediction may differ from its sender's there, master/node.py): forfeited."""
        return replace(self, credited=self.credited - ticks, forfeited=self.forfeited + ticks)

    def report(self) -> dict[str, object]:
        """For the summary: the margin, late and bunched samples, credited and forfeited ticks."""
        return {
            "used": True,
            "margin_ticks": self.margin_ticks,
            "late": self.late,
            "bunched": self.bunched,
            "credited": self.credited,
            "forfeited": self.forfeited,
        }


UNUSED = {"used": False, "margin_ticks": 0, "late": 0, "bunched": 0, "credited": 0, "forfeited": 0}


def margin_ticks(playout_s: float, rate_hz: float) -> int:
    """The margin in ticks: at least one (a frame that arrives a little after its tick on a
    link of constant delay would otherwise be late)."""
    return max(1, math.ceil(playout_s * rate_hz - 1e-9))


def frame_gap_ticks(cfg: Config, direction: str) -> int:
    """The most ticks between two frames of `direction`'s sender while it runs and is not
    blind: its heartbeat where its streams are coded (the default), else its command
    (m2s) or perception (s2m) period. A withheld tick waits this long for its proof."""
    s, rate = cfg.session, cfg.session.rate_hz
    heartbeat = max(1, int(cfg.transport.heartbeat_s * rate))
    if direction == M2S:
        every = s.cmd_divider()
        coded = cfg.deadband.omega_radps > 0.0
    else:
        every = s.perception_divider
        coded = cfg.deadband.guide_heading_deg > 0.0
    return -(-heartbeat // every) * every if coded else every


def playout_for(cfg: Config, direction: str, band: Deadband, exact_link: bool) -> Playout | None:
    """The buffer the receiver of `direction`'s wave, coded with `band`, uses: on a link that
    is not exact, unless configured off (transport.playout_s = 0) or nothing is withheld (no
    band: there is nothing to credit, and the margin would only add delay). Its margin, in
    whole ticks: the wait for a withheld tick's proof (frame_gap_ticks, less the tick the
    frame of the tick itself would take), and playout_s plus three standard deviations of
    the jitter the link is configured with (a relay's, a simulated link's)."""
    playout_s, rate = cfg.transport.playout_s, cfg.session.rate_hz
    if exact_link or playout_s <= 0.0 or band.kind == "none":
        return None
    margin = frame_gap_ticks(cfg, direction) - 1 + margin_ticks(playout_s + 3.0 * cfg.link.jitter_ms / 1000.0, rate)
    return Playout(margin, margin + margin_ticks(MAX_MARGIN_S, rate))


def played(
    playout: Playout | None, arrivals: list[Arrival], newest: WaveMsg | None, k: int
) -> tuple[WaveMsg | None, int, Playout | None]:
    """Receiver tick k: the frames accepted this tick in, the sample to play and the withheld
    ticks proven now out (Playout.release). Without a playout: the newest arrived."""
    if playout is None:
        return newest, 0, None
    for got in arrivals:
        playout = playout.arrive(got, k)
    return playout.release(k)
