"""The control loop's real-time priority (telehaptic.drivers.loop): its own thread runs at
SCHED_FIFO while it loops and gets ordinary scheduling back after; a loop that cannot keep
its rate gives the priority back instead of keeping a core."""

import os
import threading
import time

import pytest

from telehaptic.drivers.loop import GIVE_UP_S, LOOP_PRIORITY, FixedRateLoop, ask_for_priority, drop_priority


def _permitted() -> bool:
    done: list[int] = []

    def probe():  # on a thread of its own: the test's own thread keeps its scheduling
        done.append(ask_for_priority(LOOP_PRIORITY))
        drop_priority()

    t = threading.Thread(target=probe)
    t.start()
    t.join()
    return done == [LOOP_PRIORITY]


def _policy() -> int:
    return os.sched_getscheduler(0) & ~getattr(os, "SCHED_RESET_ON_FORK", 0)


needs_rt = pytest.mark.skipif(not _permitted(), reason="real-time scheduling is not permitted here")


def _in_thread(fn):
    out: list = []
    t = threading.Thread(target=lambda: out.append(fn()))
    t.start()
    t.join(30)
    return out[0]


@needs_rt
def test_the_loop_runs_at_real_time_priority_and_gives_it_back():
    def run():
        seen = []
        loop = FixedRateLoop(1000.0, LOOP_PRIORITY)
        loop.run(lambda k: seen.append(_policy()) or k < 50)
        return seen, _policy(), loop.stats()

    seen, after, stats = _in_thread(run)
    assert set(seen) == {os.SCHED_FIFO} and after == os.SCHED_OTHER
    assert stats["priority"] == LOOP_PRIORITY and not stats["gave_up_priority"]


def test_a_loop_that_asks_for_nothing_runs_as_it_is():
    def run():
        seen = []
        loop = FixedRateLoop(1000.0)
        loop.run(lambda k: seen.append(_policy()) or k < 5)
        return seen, loop.stats()

    seen, stats = _in_thread(run)
    assert set(seen) == {os.SCHED_OTHER} and stats["priority"] == 0


@needs_rt
def test_a_loop_that_never_sleeps_gives_its_priority_back():
    """Every tick takes 3 periods: it never sleeps, and after GIVE_UP_S it runs as an
    ordinary task (a real-time thread that never sleeps would starve its core)."""

    def run():
        seen = []
        start = time.monotonic()

        def busy(k):
            until = time.monotonic() + 0.003
            while time.monotonic() < until:
                pass
            seen.append((time.monotonic() - start, _policy()))
            return time.monotonic() - start < GIVE_UP_S + 0.5

        loop = FixedRateLoop(1000.0, LOOP_PRIORITY)
        loop.run(busy)
        return seen, loop.stats()

    seen, stats = _in_thread(run)
    assert stats["gave_up_priority"] and stats["priority"] == LOOP_PRIORITY
    assert seen[0][1] == os.SCHED_FIFO and seen[-1][1] == os.SCHED_OTHER
    assert all(policy == os.SCHED_FIFO for t, policy in seen if t < GIVE_UP_S * 0.9)


@needs_rt
def test_a_thread_the_loop_starts_runs_at_the_ordinary_priority():
    """Zenoh may start threads inside a tick (a session reopened): they do not inherit the
    loop's real-time priority, which only the loop's own thread has."""

    def run():
        seen = []

        def tick(k):
            t = threading.Thread(target=lambda: seen.append(_policy()))
            t.start()
            t.join()
            return False

        FixedRateLoop(1000.0, LOOP_PRIORITY).run(tick)
        return seen

    assert _in_thread(run) == [os.SCHED_OTHER]
