"""One link model for both ways of running: when each packet leaves, or that it is lost.

`LinkModel` is one direction's scheduling decision, pure: it is given the time
and the packet's size, draws from the one generator passed in, and answers
with the departure times of the copies to send (none: lost). The delay line
(netem.delayline) runs it on virtual time, the relay (netem.relay) on the
wall clock; `LinkParams` is the one parameter type of both, and a run-time
change (the relay's control port, a simulated fault schedule) replaces it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class GilbertElliott:
    """Two-state burst loss: per packet, good->bad with p_gb, bad->good with p_bg."""

    p_gb: float
    p_bg: float
    loss_good: float = 0.0
    loss_bad: float = 1.0

    def __post_init__(self) -> None:
        for name in ("p_gb", "p_bg", "loss_good", "loss_bad"):
            v = getattr(self, name)
            if not 0.0 <= v <= 1.0:
                raise ValueError(f"Gilbert-Elliott {name} must be in [0, 1], not {v!r}")

    @property
    def mean_loss(self) -> float:
        """The stationary loss rate."""
        total = self.p_gb + self.p_bg
        bad = self.p_gb / total if total > 0 else 0.0
        return bad * self.loss_bad + (1.0 - bad) * self.loss_good


@dataclass(frozen=True)
class LinkParams:
    """One direction's impairments (seconds)."""

    delay_s: float = 0.0
    jitter_s: float = 0.0  # std. dev. of a Gaussian added to the delay
    loss: float = 0.0  # Bernoulli loss probability (datagrams)
    burst: GilbertElliott | None = None  # burst loss, on top of `loss` (datagrams)
    duplicate: float = 0.0  # probability of a second copy (datagrams)
    rate_bps: float = 0.0  # rate cap, 0 for none
    outage: bool = False  # nothing passes while set
    reorder: bool = False  # datagrams: let jitter reorder them (else FIFO)

    def __post_init__(self) -> None:
        for name, hi in (("delay_s", 60.0), ("jitter_s", 10.0), ("rate_bps", 1e10)):
            v = getattr(self, name)
            if not (math.isfinite(v) and 0.0 <= v <= hi):
                raise ValueError(f"link {name} must be a number in [0, {hi:g}], not {v!r}")
        if 0.0 < self.rate_bps < 1000.0:
            raise ValueError(f"link rate_bps must be 0 (no cap) or at least 1000, not {self.rate_bps!r}")
        for name in ("loss", "duplicate"):
            v = getattr(self, name)
            if not 0.0 <= v <= 1.0:
                raise ValueError(f"link {name} must be in [0, 1], not {v!r}")

    @property
    def exact(self) -> bool:
        """A constant delay that loses, duplicates, reorders and bunches nothing."""
        return (
            self.jitter_s == 0.0
            and self.loss == 0.0
            and self.burst is None
            and self.duplicate == 0.0
            and self.rate_bps == 0.0
            and not self.outage
        )


@dataclass
class LinkCounters:
    packets_in: int = 0
    bytes_in: int = 0
    dropped: int = 0  # lost at random (Bernoulli or burst) or in an outage
    lost: int = 0  # of which at random
    held_in_outage: int = 0  # datagrams dropped in an outage
    duplicated: int = 0


class LinkModel:
    """One direction. A byte stream (TCP: `stream=True`) keeps its order and loses
    nothing (TCP retransmits): an outage holds it (`holding`) until it ends. Datagrams
    are dropped, duplicated, reordered by jitter when `reorder`, and discarded in an
    outage."""

    def __init__(self, params: LinkParams, rng: np.random.Generator, stream: bool) -> None:
        self.params = params
        self.rng = rng
        self.stream = stream
        self.counters = LinkCounters()
        self._last_due_ns: dict[object, int] = {}  # per flow (a relay's connection): its order
        self._next_free_ns = 0  # rate cap: when the link is free again
        self._bad = False

    @property
    def holding(self) -> bool:
        """A stream in an outage: nothing leaves until it ends."""
        return self.stream and self.params.outage

    def _lost(self) -> bool:
        p = self.params
        lost = p.loss > 0.0 and self.rng.random() < p.loss
        if p.burst is not None:
            ge = p.burst
            self._bad = (self.rng.random() >= ge.p_bg) if self._bad else (self.rng.random() < ge.p_gb)
            lost = lost or self.rng.random() < (ge.loss_bad if self._bad else ge.loss_good)
        return lost

    def forget(self, flow: object) -> None:
        """A flow (connection) that ended: its order is kept no more."""
        self._last_due_ns.pop(flow, None)

    def schedule(self, now_ns: int, nbytes: int, flow: object = None) -> list[int]:
        """Departure times (ns, the caller's clock) of the copies of a packet offered at
        `now_ns`; [] if it is lost. A stream keeps its order per `flow`: one connection's
        bytes never overtake each other, but a new connection does not wait behind an old
        one's (else, after 20 s of delay for a moment, the connection Zenoh opens again would
        queue behind the old one's held bytes and the link stay dead)."""
        p, c = self.params, self.counters
        c.packets_in += 1
        c.bytes_in += nbytes
        if not self.stream:
            if p.outage:
                c.held_in_outage += 1
                c.dropped += 1
                return []
            if self._lost():
                c.lost += 1
                c.dropped += 1
                return []
        copies = 1
        if not self.stream and p.duplicate > 0.0 and self.rng.random() < p.duplicate:
            copies = 2
            c.duplicated += 1
        due = []
        for _ in range(copies):
            delay = p.delay_s
            if p.jitter_s > 0.0:
                delay = max(0.0, delay + p.jitter_s * float(self.rng.standard_normal()))
            t = now_ns + int(round(delay * 1e9))
            if p.rate_bps > 0.0:
                self._next_free_ns = max(now_ns, self._next_free_ns) + int(round(8e9 * nbytes / p.rate_bps))
                t = max(t, self._next_free_ns)
            last = self._last_due_ns.get(flow, 0)
            if self.stream or not p.reorder:
                t = max(t, last)  # in order
            self._last_due_ns[flow] = max(last, t)
            due.append(t)
        return due
