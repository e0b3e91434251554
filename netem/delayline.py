"""The link of a simulated session: the link model (netem.model) on virtual time.

`DelayLine` is one direction; `SimLink` is both, with each side's end (the
`Link` a node is given) and a fault schedule applied on virtual time: the
same changes the relay's control port makes on the wall clock (an outage
on and off, a delay step, a loss burst). It carries encoded message bytes,
so what it counts is what would be on the wire; randomness comes from the
generators passed in.
"""

from __future__ import annotations

import heapq
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from .model import GilbertElliott, LinkCounters, LinkModel, LinkParams

__all__ = ["DelayLine", "Fault", "GilbertElliott", "LinkParams", "SimLink", "outage_faults"]
DIRECTIONS = ("m2s", "s2m")


@dataclass
class DelayLine:
    """One direction: `send` at virtual time t, `receive` what has arrived by t."""

    params: LinkParams
    rng: np.random.Generator
    stream: bool = False  # True: a byte stream (TCP) that an outage holds
    _queue: list = field(default_factory=list)
    _seq: int = 0

    def __post_init__(self) -> None:
        self.model = LinkModel(self.params, self.rng, self.stream)
        self.delivered_packets = 0
        self.delivered_bytes = 0

    @property
    def counters(self) -> LinkCounters:
        return self.model.counters

    def set_params(self, params: LinkParams) -> None:
        self.params = self.model.params = params

    def send(self, t_ns: int, payload: bytes, key: str = "") -> bool:
        """Offer one packet (with the stream `key` it travels on); False when it was dropped."""
        due = self.model.schedule(t_ns, len(payload))
        for arrival in due:
            heapq.heappush(self._queue, (arrival, self._seq, key, payload))
            self._seq += 1
        return bool(due)

    def receive(self, t_ns: int) -> list[tuple[str, bytes]]:
        """Every (key, packet) that has arrived by t, in arrival order."""
        out: list[tuple[str, bytes]] = []
        if self.model.holding:
            return out
        while self._queue and self._queue[0][0] <= t_ns:
            _, _, key, payload = heapq.heappop(self._queue)
            out.append((key, payload))
        self.delivered_packets += len(out)
        self.delivered_bytes += sum(len(p) for _, p in out)
        return out


@dataclass(frozen=True)
class Fault:
    """At `at_s` of virtual time, change `direction` ("m2s", "s2m" or "both"): `changes`
    are LinkParams fields (the relay's control port sets the same on the wall clock)."""

    at_s: float
    direction: str
    changes: tuple[tuple[str, Any], ...]

    @classmethod
    def of(cls, at_s: float, direction: str, **changes: Any) -> Fault:
        if direction not in (*DIRECTIONS, "both"):
            raise ValueError(f"fault direction must be m2s, s2m or both, not {direction!r}")
        return cls(at_s, direction, tuple(sorted(changes.items())))


def outage_faults(windows: tuple[tuple[float, float], ...], direction: str = "both") -> list[Fault]:
    """Outage windows [start, end) as faults (config `link.outages_s`)."""
    out = []
    for start, end in windows:
        out += [Fault.of(start, direction, outage=True), Fault.of(end, direction, outage=False)]
    return out


class _End:
    """One side's end of a SimLink: sends on its direction, drains the other one."""

    def __init__(self, link: SimLink, out: str, into: str) -> None:
        self._link, self._out, self._in = link, out, into

    def peer_present(self) -> bool:
        """An in-process link: the other side is always there ..."""
        return True

    def peer_ended(self) -> str | None:
        """... and its driver, not a message, says when the session is over."""
        return None

    @property
    def exact(self) -> bool:
        return self._link.exact

    def send(self, stream: str, data: bytes) -> None:
        self._link.lines[self._out].send(self._link.now_ns, data, stream)

    def drain(self, stream: str) -> list[bytes]:
        return self._link.take(self._in, stream)


class SimLink:
    """Both directions on the session's virtual clock (`advance(t_ns)` before each tick)."""

    def __init__(
        self,
        params: LinkParams,
        rngs: tuple[np.random.Generator, np.random.Generator],
        faults: Sequence[Fault] = (),
        stream: bool = False,
    ) -> None:
        self.lines = {d: DelayLine(params, rng, stream) for d, rng in zip(DIRECTIONS, rngs, strict=True)}
        self.faults = sorted(faults, key=lambda f: f.at_s)
        # With faults the link is not exact even before the first one: the credit the
        # reconstruction takes for withheld samples must hold for the whole session.
        self.exact = params.exact and not self.faults
        self.now_ns = 0
        self._next_fault = 0
        self._arrived: dict[str, dict[str, list[bytes]]] = {d: {} for d in DIRECTIONS}
        self.master = _End(self, "m2s", "s2m")
        self.slave = _End(self, "s2m", "m2s")

    def advance(self, t_ns: int) -> None:
        """Set the clock and apply the faults due by then."""
        self.now_ns = t_ns
        while self._next_fault < len(self.faults) and self.faults[self._next_fault].at_s * 1e9 <= t_ns:
            f = self.faults[self._next_fault]
            for d in DIRECTIONS if f.direction == "both" else (f.direction,):
                line = self.lines[d]
                line.set_params(replace(line.params, **dict(f.changes)))
            self._next_fault += 1

    def take(self, direction: str, stream: str) -> list[bytes]:
        """What has arrived on `stream` by now (a packet sent this tick with no delay too)."""
        for key, payload in self.lines[direction].receive(self.now_ns):
            self._arrived[direction].setdefault(key, []).append(payload)
        return self._arrived[direction].pop(stream, [])
