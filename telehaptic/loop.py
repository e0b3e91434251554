"""A drift-free fixed-rate loop on the wall clock, with period statistics.

Deadlines are absolute (t0 + k dt), so a late tick does not shift the ones
after it; a tick that starts more than half a period after its deadline is
an overrun.
"""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np


class FixedRateLoop:
    def __init__(self, rate_hz: float) -> None:
        self.dt_ns = int(round(1e9 / rate_hz))
        self.starts_ns: list[int] = []
        self.overruns = 0

    def run(self, step: Callable[[int], bool]) -> None:
        """Call step(k) at t0 + k dt until it returns False."""
        t0 = time.monotonic_ns()
        k = 0
        while True:
            deadline = t0 + k * self.dt_ns
            now = time.monotonic_ns()
            if deadline > now:
                time.sleep((deadline - now) / 1e9)
                now = time.monotonic_ns()
            if now - deadline > self.dt_ns // 2:
                self.overruns += 1
            self.starts_ns.append(now)
            if not step(k):
                return
            k += 1

    def stats(self) -> dict:
        if len(self.starts_ns) < 2:
            return {"ticks": len(self.starts_ns), "period_ms": {}, "overruns": self.overruns}
        periods = np.diff(np.array(self.starts_ns)) / 1e6
        return {
            "ticks": len(self.starts_ns),
            "target_ms": self.dt_ns / 1e6,
            "period_ms": {
                "p50": round(float(np.percentile(periods, 50)), 4),
                "p99": round(float(np.percentile(periods, 99)), 4),
                "max": round(float(periods.max()), 4),
            },
            "overruns": self.overruns,
        }
