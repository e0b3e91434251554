"""The slave node on an injected clock: the command watchdog (latch -> ramp -> zero on the
command's age, a lost master at once), the stops it logs, and the wave refresh rule."""

import math

import numpy as np
import pytest

from telehaptic.common.kinematics import Pose
from telehaptic.slave.node import SlaveNode
from tests.configs import replace_section
from tests.nodes import MS, HandLink, cmd, wave


@pytest.fixture
def cfg(cfg):
    """These tests drive the command omega_m itself: the thesis's operator, whose PD runs on
    the master (operator.heading "measured"; the default "local" sends a heading offset)."""
    from tests.configs import replace_section

    return replace_section(cfg, "operator", heading="measured")


DT_NS = 50 * MS
POSE = Pose(5.0, 5.0, 0.0)
FREE = np.full(16, 2.0)  # every sonar at its maximum range: nothing around


def _node(cfg, exact=True, **deadband):
    if deadband:
        cfg = replace_section(cfg, "deadband", **deadband)
    return SlaveNode(cfg, "prf", (9.0, 9.0, 0.2), (10.0, 10.0), epoch=1, exact_link=exact)


def _drive(node, link, ticks, cmd_until_tick, omega=0.5, u=1.0, first=0):
    """Tick `ticks` times from tick `first`; a command (and a wave asking ~0.45 m/s) every tick
    before `cmd_until_tick`. Returns the (t_s, scale, v, omega) of each tick."""
    out, energy = [], 0.0
    for k in range(first, first + ticks):
        t = k * DT_NS
        if k < cmd_until_tick:
            energy += 0.5 * u * u * 0.05
            link.put("m2s_cmd", cmd(k + 1, t, omega))
            link.put("m2s_wave", wave(k + 1, t, u, energy))
        tick = node.tick(t, link, POSE, FREE)
        out.append((t / 1e9, tick.command_scale, tick.v_mps, tick.omega_radps))
    return out


def test_no_command_yet_means_the_robot_stays(cfg):
    node, link = _node(cfg), HandLink()
    rows = _drive(node, link, 10, cmd_until_tick=0)
    assert all(scale == 0.0 and v == 0.0 and w == 0.0 for _, scale, v, w in rows)
    assert node.report()["stops"]["count"] == 0  # waiting for the first command is not a stop


def test_stale_commands_latch_then_ramp_then_zero(cfg):
    t = cfg.transport
    assert (t.watchdog_s, t.watchdog_ramp_s) == (0.5, 0.25)
    node, link = _node(cfg), HandLink()
    rows = _drive(node, link, 60, cmd_until_tick=20)  # the last command at tick 19 (0.95 s)
    last_cmd_s = 19 * 0.05
    fresh = rows[19]
    assert fresh[1] == 1.0 and fresh[2] > 0.1 and fresh[3] == pytest.approx(0.5)
    for t_s, scale, v, w in rows[20:]:
        age = t_s - last_cmd_s
        expect = 1.0 if age <= 0.5 + 1e-9 else max(0.0, 1.0 - (age - 0.5) / 0.25)
        assert scale == pytest.approx(expect, abs=1e-9), (t_s, age)
        # omega is held by the latch and scaled by the ramp; v also falls as the missing
        # wave's energy runs out (the reconstruction), never above the scaled command
        assert w == pytest.approx(0.5 * expect) and abs(v) <= fresh[2] * expect + 1e-12
    assert rows[-1][1:] == (0.0, 0.0, 0.0)
    rep = node.report()
    # held (ramp or zero) from the tick the age passed 0.5 s to the end
    assert rep["stops"]["count"] == 1 and rep["stops"]["at_s"] == [pytest.approx(30 * 0.05)]
    assert rep["watchdog_stopped_s"] == pytest.approx(30 * 0.05)


def test_commands_again_end_the_stop_and_a_lost_master_stops_at_once(cfg):
    node, link = _node(cfg), HandLink()
    _drive(node, link, 40, cmd_until_tick=10)  # the last at 0.45 s: held from 1.0 s to 2.0 s
    rows = _drive(node, link, 10, cmd_until_tick=60, first=40)
    assert all(scale == 1.0 for _, scale, _, _ in rows)
    assert node.report()["stops"]["count"] == 1 and node.report()["stops"]["longest_s"] == pytest.approx(1.0)
    link.put("m2s_cmd", cmd(100, 50 * DT_NS, 0.5))
    gone = node.tick(50 * DT_NS, link, POSE, peer_present=False)  # a fresh command, but no master
    assert (gone.command_scale, gone.v_mps, gone.omega_radps) == (0.0, 0.0, 0.0)


def test_a_command_older_than_the_age_bound_is_refused_and_counted(cfg):
    """On one clock (a simulated session) a frame's age is now - its stamp: one older than
    transport.max_age_s (0.5 s here: no delay, the watchdog's latch) moves nothing."""
    node, link = _node(cfg), HandLink()
    link.put("m2s_cmd", cmd(1, 0, 0.3))  # sent 10 s ago
    assert node.tick(10_000 * MS, link, POSE).command_scale == 0.0
    assert node.report()["clock"]["old_frames"] == 1 and node.inbox.rejected == 1
    link.put("m2s_cmd", cmd(2, 9_600 * MS, 0.3))  # 0.45 s old: obeyed
    assert node.tick(10_050 * MS, link, POSE).command_scale == 1.0


def test_a_lossy_refresh_only_on_a_link_that_may_lose_samples(cfg):
    """transport.wave_refresh_links = "lossy": no refresh where the link is exact."""
    from tests.configs import replace_section

    band = {"kind": "relative", "epsilon": 0.2}
    lossy = replace_section(cfg, "transport", wave_refresh_links="lossy", wave_refresh_s=1.0)
    for exact, expect in ((True, 1), (False, 100 // 20)):
        node, link = _node(lossy, exact, **band), HandLink(exact)
        _drive(node, link, 100, cmd_until_tick=100, u=0.0, omega=0.0)  # v_s constant: inside the band
        assert link.count("s2m_wave") == expect, exact  # refresh every 1 s = 20 ticks


def test_the_forward_observer_sees_each_arrival(cfg):
    node, link = _node(cfg), HandLink()
    _drive(node, link, 30, cmd_until_tick=30)
    rep = node.report()
    assert rep["forward_arrivals"] == 30 and rep["forward_min_j"] == 0.0  # all energy sent was used
    node2, link2 = _node(cfg), HandLink()
    link2.put("m2s_wave", wave(1, 0, 1.0, 0.0))  # a sender that claims no energy
    node2.tick(0, link2, POSE)
    assert node2.report()["forward_min_j"] == pytest.approx(-0.5 * 1.0 * 0.05)  # seen as a non-passive channel
    assert math.isfinite(node2.report()["forward_min_j"])


def _perception(gamma=0.0, phi=0.0, state=0, force=0.0, cap=0.5):
    from telehaptic.common.automaton import Guidance, State
    from telehaptic.slave.step import Perception

    return Perception(Pose(5.0, 5.0, phi), force, (force, 0.0), Guidance(State(state), gamma, cap), None)


def test_the_guidance_rule_sends_changes_and_a_heartbeat(cfg):
    """deadband.guide_heading_deg (issue 14): at a perception the guidance goes when the heading
    error, the state, the cap or F_s moved past its band, else every transport.heartbeat_s."""
    from tests.configs import replace_section

    # the wave banded (v_s stays put: no commands), so that the guidance does not ride on it
    coded = replace_section(cfg, "deadband", guide_heading_deg=5.0, guide_force_n=0.1, kind="constant", delta=0.1)
    node, link = _node(coded), HandLink()
    script = (
        [_perception()] * 9  # steady: the first, then the heartbeat every 4 ticks (0.2 s)
        + [_perception(gamma=math.radians(3.0))]  # 3 deg: inside the band
        + [_perception(gamma=math.radians(6.0))]  # 6 deg from the last sent: goes
        + [_perception(gamma=math.radians(6.0), state=1)]  # a new state: goes
        + [_perception(gamma=math.radians(6.0), state=1, force=0.05)]  # 0.05 N: inside
        + [_perception(gamma=math.radians(6.0), state=1, force=0.15)]  # 0.15 N: goes
        + [_perception(gamma=math.radians(6.0), phi=math.radians(6.0), state=1, force=0.15)]  # error 0: goes
    )
    sent = []
    for k, p in enumerate(script):
        before = link.count("s2m_guide")
        node.tick(k * DT_NS, link, POSE, perception=p)
        sent.append(link.count("s2m_guide") > before)
    assert [k for k, s in enumerate(sent) if s] == [0, 4, 8, 10, 11, 13, 14]
    samples, values_sent, _ = node.report()["tally"]["s2m_guide"]
    assert (samples, values_sent) == (7 * len(script), 7 * 7)  # 7 values a guidance


def test_with_the_robot_steering_itself_a_heading_change_is_no_guidance_event(cfg):
    """operator.heading "local": the master's operator acts on no heading error, so the
    heading band sends nothing (issue 14); the state and the heartbeat still do."""
    from tests.configs import replace_section

    coded = replace_section(cfg, "deadband", guide_heading_deg=5.0, guide_force_n=0.1, kind="constant", delta=0.1)
    node, link = _node(replace_section(coded, "operator", heading="local")), HandLink()
    turned = math.radians(30.0)
    script = [_perception(), _perception(gamma=turned), _perception(state=1), _perception(gamma=turned, state=1)]
    script += [_perception(state=1), _perception(gamma=turned, state=1), _perception(state=1), _perception(state=1)]
    sent = []
    for k, p in enumerate(script):
        before = link.count("s2m_guide")
        node.tick(k * DT_NS, link, POSE, perception=p)
        sent.append(link.count("s2m_guide") > before)
    assert [k for k, s in enumerate(sent) if s] == [0, 2, 6]  # the first, the new state, the heartbeat


def test_coded_guidance_rides_on_every_wave_frame(cfg):
    """At a perception, a frame that leaves for the wave carries the guidance too, and the
    guidance's heartbeat counts from it."""
    from telehaptic.common.wire import GuideMsg, WaveMsg
    from tests.configs import replace_section

    coded = replace_section(cfg, "deadband", guide_heading_deg=5.0, kind="relative", epsilon=0.2)
    node, link = _node(coded), HandLink()
    for k in range(40):  # the operator's wave grows, so v_s leaves its band now and then
        link.put("m2s_cmd", cmd(k + 1, k * DT_NS))
        link.put("m2s_wave", wave(k + 1, k * DT_NS, 0.05 * k, 0.5 * sum((0.05 * i) ** 2 for i in range(k + 1)) * 0.05))
        node.tick(k * DT_NS, link, POSE, perception=_perception())
    frames = link.frames()
    with_wave = [f for f in frames if f.part(WaveMsg) is not None]
    assert len(with_wave) >= 3 and all(f.part(GuideMsg) is not None for f in with_wave)
    ticks = [f.tick for f in frames]
    assert max(b - a for a, b in zip(ticks, ticks[1:], strict=False)) <= 4


def test_without_a_guidance_band_every_perception_goes(cfg):
    node, link = _node(cfg), HandLink()
    for k in range(6):
        node.tick(k * DT_NS, link, POSE, perception=_perception())
    node.tick(6 * DT_NS, link, POSE)  # no perception this tick: nothing to send
    assert link.count("s2m_guide") == 6 and node.report()["tally"]["s2m_guide"][0] == 6 * 7
