"""A drift-free fixed-rate loop on the wall clock, with period statistics.

Deadlines are absolute (t0 + k dt), so a late tick does not shift the ones
after it; a tick that starts more than half a period after its deadline is
an overrun. A tick that starts more than STALL_S (and 4 periods) late was
stalled (the process was stopped, swapped out, or its machine slept): the
ticks it missed are skipped, not replayed back to back, since replaying them
would act on the backlog of old commands as if it were fresh (a
2 s SIGSTOP moved the robot 0.70 m on commands up to 1.5 s old). The loop
goes on from the tick of the present; stalls are counted and reported.
"""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np

STALL_S = 0.1


class FixedRateLoop:
    def __init__(self, rate_hz: float) -> None:
        self.dt_ns = int(round(1e9 / rate_hz))
        self.starts_ns: list[int] = []
        self.overruns = 0
        self.stalls = 0
        self.stalled_ns = 0  # time lost in stalls
        self.skipped = 0  # ticks skipped
        self.stall_ns = max(4 * self.dt_ns, int(STALL_S * 1e9))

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
            if now - deadline > self.stall_ns:  # skip to the present: see the module docstring
                present = (now - t0) // self.dt_ns
                self.stalls += 1
                self.stalled_ns += now - deadline
                self.skipped += present - k
                k, deadline = present, t0 + present * self.dt_ns
            if now - deadline > self.dt_ns // 2:
                self.overruns += 1
            self.starts_ns.append(now)
            if not step(k):
                return
            k += 1

    def stats(self) -> dict:
        stalls = {"stalls": self.stalls, "stalled_s": round(self.stalled_ns / 1e9, 3), "skipped_ticks": self.skipped}
        if len(self.starts_ns) < 2:
            return {"ticks": len(self.starts_ns), "period_ms": {}, "overruns": self.overruns, **stalls}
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
            **stalls,
        }
