"""Link faults on virtual time: the same watchdog and refresh rules as the distributed
roles (they are the same nodes), in milliseconds and deterministic. Outages in each
direction, delay steps, Gilbert-Elliott loss bursts with jitter; the stop bounds the
README and docs/reliability.md state are asserted tick by tick."""

import pytest

from telehaptic.drivers.sim import Trace, run_sim
from telehaptic.maps_io import load_map
from telehaptic.netem.delayline import Fault
from telehaptic.netem.model import GilbertElliott
from telehaptic.session import SessionOptions

DELAY_S, TICK_S = 0.2, 0.05
OPTS = SessionOptions(map="map1", delay_ms=200.0, deadband="relative:0.2", time_limit_s=150.0)


def _outages(direction, windows):
    return [f for a, b in windows for f in (Fault.of(a, direction, outage=True), Fault.of(b, direction, outage=False))]


WINDOWS = [(3.0, 3.5), (6.0, 8.0), (11.0, 21.0)]


def _run(cfg, faults, opts=OPTS):
    trace = Trace()
    s = run_sim(opts, cfg, load_map(opts.map, cfg.robot.body_radius_m), trace, faults=faults)
    assert s["reached_goal"] and not s["collided"], (s["time_s"], s["collision"])
    assert s["energy"]["forward_min_j"] >= 0.0 and s["energy"]["backward_min_j"] >= 0.0, s["energy"]
    return s, trace


def _moving_late(trace, windows, bound_s):
    """Ticks on which the robot moved from bound_s after an outage began to its end."""
    late = []
    for start, end in windows:
        late += [
            t for t, v in zip(trace.t_s, trace.v_mps, strict=True) if start + bound_s <= t - TICK_S <= end and v != 0.0
        ]
    return late


def _every_tick(cfg):
    """The command and guidance at every tick (--profile dense). Coded (the default), the last
    of either may be a heartbeat up to transport.heartbeat_s older when an outage begins, so
    the stop comes no later."""
    from tests.configs import replace_section

    return replace_section(cfg, "deadband", omega_radps=0.0, guide_heading_deg=0.0)


@pytest.mark.parametrize("coded", [False, True], ids=["every-tick", "coded"])
def test_m2s_outages_stop_the_robot_within_the_bound_and_the_session_resumes(cfg, coded):
    cfg = cfg if coded else _every_tick(cfg)
    s, trace = _run(cfg, _outages("m2s", WINDOWS))
    t = cfg.transport
    # the last command arrives DELAY_S after the outage began; the watchdog latches it
    # watchdog_s more, then ramps it to zero over watchdog_ramp_s
    bound = DELAY_S + t.watchdog_s + t.watchdog_ramp_s + TICK_S
    assert _moving_late(trace, WINDOWS, bound) == []
    # the 2 s and 10 s outages each stopped it (the 0.5 s one is within the latch)
    assert s["stops"]["count"] >= 2 and s["stops"]["longest_s"] >= 9.0
    # and before the bound it did move: the outage was felt at the bound, not earlier by luck
    assert any(v != 0.0 for tt, v in zip(trace.t_s, trace.v_mps, strict=True) if 11.0 < tt - TICK_S < 11.0 + DELAY_S)


@pytest.mark.parametrize("coded", [False, True], ids=["every-tick", "coded"])
def test_s2m_outages_stop_the_robot_through_the_blind_master(cfg, coded):
    cfg = cfg if coded else _every_tick(cfg)
    s, trace = _run(cfg, _outages("s2m", WINDOWS))
    t = cfg.transport
    # the last guidance reaches the master DELAY_S after the outage began; watchdog_s later
    # it holds its commands (its operator lets go over the ramp), the last of which reaches
    # the slave DELAY_S later, whose watchdog stops the robot watchdog + ramp after that
    bound = 2 * DELAY_S + 2 * t.watchdog_s + t.watchdog_ramp_s + 2 * TICK_S
    assert _moving_late(trace, WINDOWS, bound) == []
    assert s["stops"]["count"] >= 2 and s["stops"]["longest_s"] >= 8.0
    assert s["master_blind_s"] >= 1.0 + 9.0


def test_delay_steps_stay_passive_and_reach_the_goal(cfg):
    steps = [Fault.of(3.0, "both", delay_s=1.0), Fault.of(8.0, "both", delay_s=0.2)]
    s, _ = _run(cfg, steps)
    assert s["stops"]["count"] >= 1  # the step to 1 s left the slave without commands for > 0.75 s


def test_loss_bursts_and_jitter_without_deadband(cfg):
    faults = [
        Fault.of(0.0, "both", burst=GilbertElliott(0.05, 0.2)),
        Fault.of(4.0, "both", jitter_s=0.05, delay_s=1.0),
        Fault.of(9.0, "both", jitter_s=0.05, delay_s=0.2),
        Fault.of(14.0, "both", jitter_s=0.0, burst=None),
    ]
    s, _ = _run(cfg, faults, SessionOptions(map="map1", delay_ms=200.0, time_limit_s=150.0))
    assert s["link"]["m2s_lost"] > 20 and s["link"]["s2m_lost"] > 20


def test_a_config_outage_window_is_a_fault_of_both_directions(cfg):
    from tests.configs import replace_section

    windowed = replace_section(cfg, "link", outages_s=((5.0, 7.0),))
    s, trace = _run(windowed, [])
    # the watchdog's latch after the last command, which (coded) may be a heartbeat old
    latest = 5.0 + DELAY_S + cfg.transport.watchdog_s + TICK_S
    assert s["stops"]["count"] == 1
    assert latest - cfg.transport.heartbeat_s - 0.06 <= s["stops"]["at_s"][0] <= latest + 0.06


def test_a_rate_cap_on_virtual_time(cfg):
    """Sent every tick, the guidance alone is ~1.5 kB/s at 20 Hz: behind a 1 kB/s cap its queue
    grows and the master steers on ever older guidance (a command's age is judged on its
    arrival); the session stays passive and collides with nothing. With room enough the cap
    changes nothing but the reconstruction's credit. Coded (the default), the same 1 kB/s
    carries the whole session."""
    from tests.configs import replace_section

    spec = load_map("map1_wide", cfg.robot.body_radius_m)  # nothing near: only the stale steering can stop it
    tight = run_sim(OPTS, replace_section(_every_tick(cfg), "link", rate_bps=8_000.0), spec)
    roomy = run_sim(OPTS, replace_section(_every_tick(cfg), "link", rate_bps=64_000.0), spec)
    coded = run_sim(OPTS, replace_section(cfg, "link", rate_bps=8_000.0), spec)
    for s in (tight, roomy, coded):
        assert not s["collided"] and s["energy"]["forward_min_j"] >= 0.0 and s["energy"]["backward_min_j"] >= 0.0
    assert roomy["reached_goal"] and not tight["reached_goal"] and coded["reached_goal"]
    refresh_s = cfg.transport.wave_refresh_s
    assert roomy["streams"]["s2m_wave"]["sent"] > roomy["time_s"] / refresh_s - 1  # a refresh every 2 s
