"""One direction of the relay: packets enter with `offer` and leave, at the time the link
model gives each (netem.model), from one thread that sleeps until the next departure."""

from __future__ import annotations

import heapq
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from .model import LinkCounters, LinkModel, LinkParams


@dataclass
class DirectionStats:
    """What left the relay (the model's counters hold what entered and was dropped)."""

    packets_out: int = 0
    bytes_out: int = 0
    late_max_s: float = 0.0  # worst departure after its due time
    late_sum_s: float = 0.0

    def as_dict(self, model: LinkCounters) -> dict:
        return {
            "packets_in": model.packets_in,
            "bytes_in": model.bytes_in,
            "packets_out": self.packets_out,
            "bytes_out": self.bytes_out,
            "dropped": model.dropped,
            "duplicated": model.duplicated,
            "held_in_outage": model.held_in_outage,
            "late_max_s": self.late_max_s,
            "late_mean_s": self.late_sum_s / self.packets_out if self.packets_out else 0.0,
        }


class Scheduler:
    """One direction: packets enter with `offer`, leave through `send` at the time the
    link model (netem.model, the same as a simulated session's) gives them."""

    def __init__(
        self,
        name: str,
        params: LinkParams,
        rng: np.random.Generator,
        stream: bool,
        send: Callable[[object, bytes], None],
    ) -> None:
        self.name = name
        self.model = LinkModel(params, rng, stream)
        self.send = send
        self.stats = DirectionStats()
        self._heap: list = []
        self._seq = 0
        self._cv = threading.Condition()
        self._closed = False
        self._thread = threading.Thread(target=self._run, name=f"relay-{name}", daemon=True)
        self._thread.start()

    @property
    def params(self) -> LinkParams:
        return self.model.params

    def set_params(self, params: LinkParams) -> None:
        with self._cv:
            self.model.params = params
            self._cv.notify()

    def offer(self, dest: object, data: bytes) -> None:
        """A packet for `dest`; a stream keeps its order per destination (connection)."""
        now_ns = time.monotonic_ns()
        with self._cv:
            flow = dest if self.model.stream else None
            for due_ns in self.model.schedule(now_ns, len(data), flow):
                heapq.heappush(self._heap, (due_ns, self._seq, dest, data))
                self._seq += 1
            self._cv.notify()

    def _run(self) -> None:
        while True:
            with self._cv:
                while not self._closed:
                    if self._heap and not self.model.holding:
                        wait = (self._heap[0][0] - time.monotonic_ns()) / 1e9
                        if wait <= 0.0:
                            break
                        self._cv.wait(min(wait, 0.05))
                    else:
                        self._cv.wait(0.05)
                if self._closed:
                    return
                due_ns, _, dest, data = heapq.heappop(self._heap)
            late = (time.monotonic_ns() - due_ns) / 1e9
            try:
                self.send(dest, data)
            except OSError:
                continue
            with self._cv:
                st = self.stats
                st.packets_out += 1
                st.bytes_out += len(data)
                st.late_max_s = max(st.late_max_s, late)
                st.late_sum_s += late

    def pending_for(self, dest: object) -> bool:
        with self._cv:
            return any(entry[2] is dest for entry in self._heap)

    def forget(self, dest: object) -> None:
        with self._cv:
            self.model.forget(dest)

    def close(self) -> None:
        with self._cv:
            self._closed = True
            self._cv.notify()
