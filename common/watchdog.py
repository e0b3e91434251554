"""Stale input: latch, then ramp, then zero, on the age of the last accepted message.

The slave applies it to the robot's command (age of the last command), the
master to its operator (age of the last guidance: a blind operator lets go).
Ages are differences of the node's own tick times, so no clock is shared
between the two sides.
"""

from __future__ import annotations

from dataclasses import dataclass, field


def watchdog_scale(age_s: float | None, latch_s: float, ramp_s: float) -> float:
    """1 while the last accepted message is at most `latch_s` old, then linearly down
    to 0 over `ramp_s`, and 0 after that or when nothing was accepted yet."""
    if age_s is None or age_s > latch_s + ramp_s:
        return 0.0
    if age_s <= latch_s:
        return 1.0
    return 1.0 - (age_s - latch_s) / ramp_s


@dataclass
class StopLog:
    """When a watchdog held its side: ticks below full scale, and the intervals
    [first tick, tick after the last) of each hold that ended or is still on."""

    held_ticks: int = 0
    intervals: list[tuple[int, int]] = field(default_factory=list)
    since: int | None = None

    def tick(self, k: int, scale: float) -> None:
        if scale < 1.0:
            self.held_ticks += 1
            if self.since is None:
                self.since = k
        elif self.since is not None:
            self.intervals.append((self.since, k))
            self.since = None

    def closed(self, end_tick: int) -> list[tuple[int, int]]:
        """Every interval, the one still open ending at `end_tick`."""
        return self.intervals + ([(self.since, end_tick)] if self.since is not None else [])


@dataclass(frozen=True)
class Lateness:
    """How late a peer's frames arrive, against the earliest any arrived.

    arrival - send time, at its smallest over the session, is the link's own delay plus
    the offset between the two clocks; neither needs to be known. A frame that arrives
    later than that was held somewhere (a backlog after this process stalled, a link that
    slowed down, a relay told to delay), and its command is as old as that: the watchdog
    judges it by `due_ns`, the time it would have arrived on the link's fastest path, not
    by when it was drained. In a session on a constant delay every frame is due when it
    arrives, so nothing changes there.
    """

    least_ns: int | None = None
    late: int = 0  # frames later than the least by more than `bound_ns` of `seen`

    def seen(self, sent_ns: int, now_ns: int, bound_ns: int) -> Lateness:
        latency = now_ns - sent_ns
        least = latency if self.least_ns is None else min(self.least_ns, latency)
        return Lateness(least, self.late + int(latency - least > bound_ns))

    def due_ns(self, sent_ns: int) -> int:
        return sent_ns if self.least_ns is None else sent_ns + self.least_ns

    def freshest_ns(self, last_ns: int | None, sent_ns: int) -> int:
        """When the newest of a stream's messages would have arrived on time: the one
        before (`last_ns`, None for none) or this one, sent at `sent_ns`. A watchdog's
        age counts from it."""
        due = self.due_ns(sent_ns)
        return due if last_ns is None else max(last_ns, due)
