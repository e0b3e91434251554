"""A drift-free fixed-rate loop on the wall clock, with period statistics.

Deadlines are absolute (t0 + k dt), so a late tick does not shift the ones
after it; a tick that starts more than half a period after its deadline is
an overrun. A tick that starts more than STALL_S (and 4 periods) late was
stalled (the process was stopped, swapped out, or its machine slept): the
ticks it missed are skipped, not replayed back to back, since replaying them
would act on the backlog of old commands as if it were fresh (a
2 s SIGSTOP moved the robot 0.70 m on commands up to 1.5 s old). The loop
goes on from the tick of the present; stalls are counted and reported.

A loop may ask for real-time scheduling (`priority`, SCHED_FIFO, for its own thread only):
then no ordinary task of the machine (Zenoh's threads, the telemetry writers, the relay)
delays a tick's start. The OS may refuse (no privilege: a container, a user without
rtprio); the loop then runs as it is, and its stats say what it got. A real-time loop that
cannot keep its rate would never sleep and starve its core, so after GIVE_UP_S without a
sleep it goes back to ordinary scheduling, and says so in its stats.
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable

import numpy as np

STALL_S = 0.1
LOOP_PRIORITY = 10  # SCHED_FIFO's 1-99: above every ordinary task, below the kernel's own (50)
GIVE_UP_S = 1.0


def ask_for_priority(priority: int) -> int:
    """SCHED_FIFO at `priority` for the calling thread (0: ordinary scheduling); what was
    granted. Never on a single core, where a real-time loop leaves nothing for the rest."""
    if priority <= 0 or not hasattr(os, "sched_setscheduler") or len(os.sched_getaffinity(0)) < 2:
        return 0
    try:  # a thread the loop starts (Zenoh's, on a reopen) does not inherit it
        os.sched_setscheduler(0, os.SCHED_FIFO | getattr(os, "SCHED_RESET_ON_FORK", 0), os.sched_param(priority))
    except OSError:  # not permitted here: the loop runs at the ordinary priority
        return 0
    return priority


def drop_priority() -> None:
    if hasattr(os, "sched_setscheduler"):
        os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))


class FixedRateLoop:
    def __init__(self, rate_hz: float, priority: int = 0) -> None:
        self.priority = priority  # asked for; `granted` is what the OS gave (0: ordinary)
        self.granted = 0
        self.gave_up = False
        self.dt_ns = int(round(1e9 / rate_hz))
        self.starts_ns: list[int] = []
        self.overruns = 0
        self.stalls = 0
        self.stalled_ns = 0  # time lost in stalls
        self.skipped = 0  # ticks skipped
        self.stall_ns = max(4 * self.dt_ns, int(STALL_S * 1e9))

    def run(self, step: Callable[[int], bool]) -> None:
        """Call step(k) at t0 + k dt until it returns False (in the calling thread, at the
        priority asked for while it runs)."""
        self.granted = ask_for_priority(self.priority)
        try:
            self._run(step)
        finally:
            if self.granted and not self.gave_up:
                drop_priority()

    def _run(self, step: Callable[[int], bool]) -> None:
        t0 = time.monotonic_ns()
        k = 0
        awake_since: int | None = None  # the start of a stretch without a sleep
        while True:
            deadline = t0 + k * self.dt_ns
            now = time.monotonic_ns()
            if deadline > now:
                time.sleep((deadline - now) / 1e9)
                now = time.monotonic_ns()
                awake_since = None
            elif awake_since is None:
                awake_since = now
            elif now - awake_since > GIVE_UP_S * 1e9 and self.granted and not self.gave_up:
                drop_priority()  # it cannot keep its rate: it shall not keep the core
                self.gave_up = True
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
        stalls = {
            "stalls": self.stalls,
            "stalled_s": round(self.stalled_ns / 1e9, 3),
            "skipped_ticks": self.skipped,
            "priority": self.granted,
            "gave_up_priority": self.gave_up,
        }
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
