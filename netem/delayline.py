"""An in-process link on virtual time: delay, jitter, loss, bursts and outages.

It carries encoded message bytes, so what it counts is what would be on the
wire. Time is integer nanoseconds of the session's clock; randomness comes
from the one generator passed in.
"""

from __future__ import annotations

import heapq
import math
from dataclasses import dataclass, field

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
    """One direction of a link."""

    delay_s: float = 0.0
    jitter_s: float = 0.0                  # std. dev. of a Gaussian added to the delay
    loss: float = 0.0                      # Bernoulli loss probability
    burst: GilbertElliott | None = None    # burst loss, on top of `loss`
    outages: tuple[tuple[float, float], ...] = ()   # [start, end) windows in which nothing passes
    reorder: bool = False                  # let jitter reorder packets (else FIFO)

    def __post_init__(self) -> None:
        for name in ("delay_s", "jitter_s"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0.0):
                raise ValueError(f"link {name} must be a finite number >= 0, not {v!r}")
        if not 0.0 <= self.loss <= 1.0:
            raise ValueError(f"link loss must be in [0, 1], not {self.loss!r}")
        for start, end in self.outages:
            if not (0.0 <= start < end):
                raise ValueError(f"outage [{start}, {end}) must have 0 <= start < end")


@dataclass
class LinkCounters:
    sent_packets: int = 0
    sent_bytes: int = 0
    delivered_packets: int = 0
    delivered_bytes: int = 0
    lost_packets: int = 0          # random loss (Bernoulli or burst)
    outage_packets: int = 0        # dropped inside an outage


@dataclass
class DelayLine:
    """One direction: `send` at virtual time t, `receive` what has arrived by t."""

    params: LinkParams
    rng: np.random.Generator
    counters: LinkCounters = field(default_factory=LinkCounters)
    _queue: list = field(default_factory=list)
    _seq: int = 0
    _last_arrival_ns: int = 0
    _bad: bool = False

    def _lost(self) -> bool:
        p = self.params
        lost = p.loss > 0.0 and self.rng.random() < p.loss
        if p.burst is not None:
            ge = p.burst
            self._bad = (self.rng.random() >= ge.p_bg) if self._bad else (self.rng.random() < ge.p_gb)
            lost = lost or self.rng.random() < (ge.loss_bad if self._bad else ge.loss_good)
        return lost

    def in_outage(self, t_ns: int) -> bool:
        t = t_ns * 1e-9
        return any(start <= t < end for start, end in self.params.outages)

    def send(self, t_ns: int, payload: bytes, key: str = "") -> bool:
        """Offer one packet (with the stream `key` it travels on); False when it was dropped."""
        c = self.counters
        c.sent_packets += 1
        c.sent_bytes += len(payload)
        if self.in_outage(t_ns):
            c.outage_packets += 1
            return False
        if self._lost():
            c.lost_packets += 1
            return False
        delay = self.params.delay_s
        if self.params.jitter_s > 0.0:
            delay = max(0.0, delay + self.params.jitter_s * float(self.rng.standard_normal()))
        arrival = t_ns + int(round(delay * 1e9))
        if not self.params.reorder:
            arrival = max(arrival, self._last_arrival_ns)
        self._last_arrival_ns = max(self._last_arrival_ns, arrival)
        heapq.heappush(self._queue, (arrival, self._seq, key, payload))
        self._seq += 1
        return True

    def receive(self, t_ns: int) -> list[tuple[str, bytes]]:
        """Every (key, packet) that has arrived by t, in arrival order."""
        out = []
        while self._queue and self._queue[0][0] <= t_ns:
            _, _, key, payload = heapq.heappop(self._queue)
            out.append((key, payload))
        self.counters.delivered_packets += len(out)
        self.counters.delivered_bytes += sum(len(p) for _, p in out)
        return out

    def reset(self) -> None:
        """Empty the queue and the counters (a new session)."""
        self._queue.clear()
        self._seq = 0
        self._last_arrival_ns = 0
        self._bad = False
        self.counters = LinkCounters()
