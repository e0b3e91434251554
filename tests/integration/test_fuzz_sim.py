"""Hostile messages injected into a simulated session's links (every kind of
telehaptic.hostile, on every stream): none is acted on, each is counted in
`rejected`, and the trajectory is the same as without them, to the bit."""

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import telehaptic.sim as sim_module
from telehaptic.common.wire import CmdMsg, GuideMsg, WaveMsg
from telehaptic.configfile import load_config
from telehaptic.hostile import KINDS, hostile
from telehaptic.maps_io import load_map
from telehaptic.netem.delayline import DelayLine
from telehaptic.session import SessionOptions
from telehaptic.sim import Trace, run_sim

EXPECT = {("m2s", "wave"): WaveMsg, ("m2s", "cmd"): CmdMsg, ("s2m", "wave"): WaveMsg, ("s2m", "guide"): GuideMsg}
CFG = load_config([], [])
SPEC = load_map("map2", CFG.robot.body_radius_m)
OPTS = SessionOptions(map="map2", algorithm="prf", delay_ms=200.0, deadband="relative:0.2", seed=3,
                      time_limit_s=40.0)


def _clean():
    trace = Trace()
    return run_sim(OPTS, CFG, SPEC, trace), trace


CLEAN_SUMMARY, CLEAN_TRACE = _clean()


def _fuzzed(plan: list[str], every: int, seed: int):
    """Run with each link also delivering a hostile payload every `every` ticks
    on each of its streams, cycling through `plan`; returns summary, trace, injected."""
    rng = np.random.default_rng(seed)
    injected = {f"{d}_{k}": 0 for d, k in EXPECT}
    lines = []

    class HostileLine(DelayLine):
        def __init__(self, *a, **kw):
            super().__init__(*a, **kw)
            self.direction = ("m2s", "s2m")[len(lines)]          # run_sim makes m2s first, then s2m
            self.seen: dict[str, bytes] = {}
            self.calls = 0
            lines.append(self)

        def receive(self, t_ns):
            got = super().receive(t_ns)
            out = list(got)
            self.calls += 1
            if self.calls % every == 0:
                for (d, key), expect in EXPECT.items():
                    if d == self.direction and key in self.seen:
                        kind = plan[(self.calls // every) % len(plan)]
                        out.append((key, hostile(kind, self.seen[key], expect, rng)))
                        injected[f"{d}_{key}"] += 1
            for key, payload in got:                 # the newest real message, once delivered
                self.seen[key] = payload
            return out

    real = sim_module.DelayLine
    sim_module.DelayLine = HostileLine
    try:
        trace = Trace()
        return run_sim(OPTS, CFG, SPEC, trace), trace, injected
    finally:
        sim_module.DelayLine = real


@settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(plan=st.lists(st.sampled_from(KINDS), min_size=1, max_size=6), every=st.integers(1, 7),
       seed=st.integers(0, 2**31 - 1))
def test_hostile_messages_are_rejected_counted_and_change_nothing(plan, every, seed):
    summary, trace, injected = _fuzzed(plan, every, seed)
    assert sum(injected.values()) > 0
    for stream, n in injected.items():
        assert summary["streams"][stream]["rejected"] == n, (stream, plan)
    assert trace.x_m == CLEAN_TRACE.x_m and trace.y_m == CLEAN_TRACE.y_m          # the same trajectory
    assert trace.force_m == CLEAN_TRACE.force_m
    for key in ("reached_goal", "collided", "time_s", "energy"):
        assert summary[key] == CLEAN_SUMMARY[key]


def test_every_kind_on_every_stream_in_one_session():
    summary, trace, injected = _fuzzed(list(KINDS), 1, 0)
    assert CLEAN_SUMMARY["reached_goal"] and summary["reached_goal"] and trace.x_m == CLEAN_TRACE.x_m
    assert all(n > 100 for n in injected.values())
    assert all(summary["streams"][s]["rejected"] == n for s, n in injected.items())
