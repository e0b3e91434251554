"""Hostile frames injected into a simulated session's links (every kind of
bench.hostile, both directions): none is acted on, each is counted in
`rejected` (the direction's frames, and each of its streams), and the
trajectory is the same as without them, to the bit."""

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from bench.hostile import KINDS, hostile
from telehaptic.common.ports import DIRECTION, STREAMS_OF
from telehaptic.configfile import load_config
from telehaptic.drivers.sim import Trace, run_sim
from telehaptic.maps_io import load_map
from telehaptic.session import SessionOptions

KEYS = tuple(DIRECTION)  # the link's keys: one frame per direction
CFG = load_config([], [])
SPEC = load_map("map2", CFG.robot.body_radius_m)
OPTS = SessionOptions(map="map2", algorithm="prf", delay_ms=200.0, deadband="relative:0.2", seed=3, time_limit_s=40.0)


def _clean():
    trace = Trace()
    return run_sim(OPTS, CFG, SPEC, trace), trace


CLEAN_SUMMARY, CLEAN_TRACE = _clean()


class HostileEnd:
    """A node's link end that also delivers a hostile payload every `every` drains of
    its direction, made from the newest real frame of it (bench.hostile)."""

    def __init__(self, end, plan, every, rng, injected):
        self.end, self.plan, self.every, self.rng, self.injected = end, plan, every, rng, injected
        self.seen: dict[str, bytes] = {}
        self.calls: dict[str, int] = {}

    @property
    def exact(self):
        return self.end.exact

    def send(self, stream, data):
        self.end.send(stream, data)

    def drain(self, stream):
        got = self.end.drain(stream)
        out = list(got)
        n = self.calls[stream] = self.calls.get(stream, 0) + 1
        if n % self.every == 0 and stream in self.seen:
            kind = self.plan[(n // self.every) % len(self.plan)]
            out.append(hostile(kind, self.seen[stream], DIRECTION[stream], self.rng))
            self.injected[stream] += 1
        if got:  # the newest real message, once delivered
            self.seen[stream] = got[-1]
        return out


def _fuzzed(plan: list[str], every: int, seed: int):
    """Run with each node's link end also delivering hostile payloads; returns summary, trace, injected."""
    rng = np.random.default_rng(seed)
    injected = {k: 0 for k in KEYS}

    def links(master_end, slave_end):
        return (HostileEnd(master_end, plan, every, rng, injected), HostileEnd(slave_end, plan, every, rng, injected))

    trace = Trace()
    return run_sim(OPTS, CFG, SPEC, trace, links=links), trace, injected


@settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    plan=st.lists(st.sampled_from(KINDS), min_size=1, max_size=6),
    every=st.integers(1, 7),
    seed=st.integers(0, 2**31 - 1),
)
def test_hostile_messages_are_rejected_counted_and_change_nothing(plan, every, seed):
    summary, trace, injected = _fuzzed(plan, every, seed)
    assert sum(injected.values()) > 0
    for key, n in injected.items():
        direction = DIRECTION[key]
        assert summary["frames"][direction]["rejected"] == n, (key, plan)
        assert all(summary["streams"][s]["rejected"] == n for s in STREAMS_OF[direction])
    assert trace.x_m == CLEAN_TRACE.x_m and trace.y_m == CLEAN_TRACE.y_m  # the same trajectory
    assert trace.force_m == CLEAN_TRACE.force_m
    for key in ("reached_goal", "collided", "time_s", "energy"):
        assert summary[key] == CLEAN_SUMMARY[key]


def test_every_kind_on_every_stream_in_one_session():
    summary, trace, injected = _fuzzed(list(KINDS), 1, 0)
    assert CLEAN_SUMMARY["reached_goal"] and summary["reached_goal"] and trace.x_m == CLEAN_TRACE.x_m
    assert all(n > 100 for n in injected.values())
    assert all(summary["frames"][DIRECTION[k]]["rejected"] == n for k, n in injected.items())


def test_extreme_values_are_refused_before_they_move_the_guard():
    """Issue 15 finding 4: a 1e300 wave or energy, command or force, with the real epoch and
    a far-ahead seq. Were any accepted, the energy account (and the supervisor) would be
    gone, or every real frame after it refused as stale; instead each is refused, the
    session is the clean one to the bit, and it reaches its goal."""
    summary, trace, injected = _fuzzed(["extreme"], 3, 7)
    assert all(n > 50 for n in injected.values())
    assert all(summary["frames"][DIRECTION[k]]["rejected"] == n for k, n in injected.items())
    assert summary["reached_goal"] and trace.x_m == CLEAN_TRACE.x_m and summary["energy"] == CLEAN_SUMMARY["energy"]
