"""The master node on an injected clock: the feedback watchdog (a blind operator lets go:
latch -> ramp -> zero on the guidance's age, then the commands are held so that the
slave's own watchdog stops the robot), and the felt-force observer."""

import pytest

from telehaptic.master.node import MasterNode
from telehaptic.master.operators import Autopilot
from tests.nodes import MS, HandLink, guide


@pytest.fixture
def cfg(cfg):
    """These tests drive the command omega_m itself: the thesis's operator, whose PD runs on
    the master (operator.heading "measured"; the default "local" sends a heading offset)."""
    from tests.configs import replace_section

    return replace_section(cfg, "operator", heading="measured")


DT_NS = 50 * MS


def _node(cfg, exact=True):
    return MasterNode(cfg, epoch=2, operator=Autopilot(cfg.operator, cfg.wheel), exact_link=exact)


def _run(node, link, ticks, guide_until, first=0, gamma=1.0, force=0.0):
    rows = []
    for k in range(first, first + ticks):
        t = k * DT_NS
        if k < guide_until:
            link.put("s2m_guide", guide(k + 1, t, gamma=gamma, phi=0.0, force=force))
        before = link.count("m2s_cmd")
        out = node.tick(t, link)
        rows.append(
            (t / 1e9, out.operator_scale, out.step.omega_radps, out.step.xdot_m, link.count("m2s_cmd") > before)
        )
    return rows


def test_no_guidance_yet_no_command(cfg):
    node, link = _node(cfg), HandLink()
    rows = _run(node, link, 10, guide_until=0)
    assert link.count("m2s_cmd") == 0 and all(scale == 0.0 for _, scale, *_ in rows)
    assert link.count("m2s_wave") >= 1  # the wave channel runs (u_m = 0)


def test_a_blind_operator_lets_go_then_holds_the_commands(cfg):
    node, link = _node(cfg), HandLink()
    rows = _run(node, link, 60, guide_until=20)  # the last guidance at tick 19 (0.95 s)
    seen = rows[19]
    assert seen[1] == 1.0 and seen[2] > 0.5 and seen[4]
    for t_s, scale, _, _, sent in rows[20:]:
        age = t_s - 0.95
        expect = 1.0 if age <= 0.5 + 1e-9 else max(0.0, 1.0 - (age - 0.5) / 0.25)
        assert scale == pytest.approx(expect, abs=1e-9)
        assert sent == (expect == 1.0), t_s  # held once blind: the slave's watchdog stops it
    assert rows[-1][3] < 0.5 * max(r[3] for r in rows)  # the hand let go: the wheel slows down
    assert node.report()["blind_s"] == pytest.approx(30 * 0.05)


def test_guidance_again_and_the_commands_resume(cfg):
    node, link = _node(cfg), HandLink()
    _run(node, link, 40, guide_until=10)
    rows = _run(node, link, 5, guide_until=100, first=40)
    assert all(r[1] == 1.0 and r[4] for r in rows)


def test_the_felt_force_error_is_against_the_force_the_guidance_reported(cfg):
    node, link = _node(cfg), HandLink()
    _run(node, link, 40, guide_until=40, gamma=0.0, force=0.7)
    rep = node.report()
    assert rep["transparency_ticks"] == 40
    # no wave came back: F_m = b xdot_m, nothing like the 0.7 N reported; the error says so
    assert rep["transparency_rmse_n"] > 0.3


def test_a_lossy_refresh_only_on_a_link_that_may_lose_samples(cfg):
    """transport.wave_refresh_links = "lossy": no refresh where the link is exact."""
    from tests.configs import replace_section

    banded = replace_section(cfg, "deadband", kind="relative")
    banded = replace_section(banded, "transport", wave_refresh_links="lossy", wave_refresh_s=1.0)
    for exact, expect in ((True, 1), (False, 100 // 20)):
        node, link = MasterNode(banded, 2, Autopilot(cfg.operator, cfg.wheel), exact), HandLink(exact)
        for k in range(100):  # no guidance: the wheel rests, u_m stays 0
            node.tick(k * DT_NS, link)
        assert link.count("m2s_wave") == expect, exact  # refresh every 1 s = 20 ticks


def _coded(cfg, band=0.05, heartbeat_s=0.2):
    from tests.configs import replace_section

    cfg = replace_section(cfg, "deadband", omega_radps=band)
    return _node(replace_section(cfg, "transport", heartbeat_s=heartbeat_s))


def test_a_coded_command_goes_when_omega_moves_or_as_a_heartbeat(cfg):
    """deadband.omega_radps: at a command tick omega_m is sent when it left the band around
    the last one sent, else every transport.heartbeat_s (the slave's watchdog sees the master)."""
    from telehaptic.common.wire import CmdMsg, WaveMsg
    from tests.configs import replace_section

    # the wave at 40 x 0.05 s tick: u_m is sent every tick, and the command rides on each
    node, link = _coded(cfg), HandLink()
    _run(node, link, 40, guide_until=40, gamma=0.0)
    assert node.report()["tally"]["m2s_cmd"][:2] == [40, 40]
    # the wave banded: heading error 0 throughout, omega_m stays 0, so the command goes alone
    # only as the heartbeat, 4 ticks (0.2 s) after the last frame
    node, link = _coded(replace_section(cfg, "deadband", kind="constant", delta=0.1)), HandLink()
    _run(node, link, 40, guide_until=40, gamma=0.0)
    frames = link.frames()
    alone = [i for i, f in enumerate(frames) if f.part(WaveMsg) is None]
    assert alone and all(frames[i].tick - frames[i - 1].tick == 4 for i in alone if i > 0)
    assert all(f.part(CmdMsg) is not None for f in frames)
    samples, sent, _ = node.report()["tally"]["m2s_cmd"]
    assert samples == 40 and sent == len(frames) < 20
    # a turn: omega_m jumps by far more than the band, so it goes at once
    node2, link2 = _coded(cfg), HandLink()
    _run(node2, link2, 6, guide_until=6, gamma=0.0)
    turn = _run(node2, link2, 1, guide_until=100, first=6, gamma=1.0)
    assert turn[0][4] and abs(turn[0][2]) > 0.05


def test_a_coded_command_rides_on_every_wave_frame(cfg):
    """A frame that leaves for the wave carries the command too (bytes, not a packet), and
    restarts the command's heartbeat: no frame goes for the command alone right after one."""
    from telehaptic.common.wire import CmdMsg, WaveMsg
    from tests.configs import replace_section

    node, link = _coded(replace_section(cfg, "deadband", kind="relative", epsilon=0.2)), HandLink()
    # a steady turn (omega_m constant: inside its band) while the wheel speeds up (u_m moves)
    _run(node, link, 60, guide_until=60, gamma=0.3)
    frames = link.frames()
    with_wave = [f for f in frames if f.part(WaveMsg) is not None]
    assert len(with_wave) >= 3 and all(f.part(CmdMsg) is not None for f in with_wave)
    ticks = [f.tick for f in frames]
    # the heartbeat (4 ticks) counts from the last frame: no gap longer, none needed shorter
    # for the command alone
    assert max(b - a for a, b in zip(ticks, ticks[1:], strict=False)) <= 4
    assert len(frames) < 60 / 2


def test_after_a_hold_the_first_coded_command_goes_at_once(cfg):
    node, link = _coded(cfg, heartbeat_s=0.45), HandLink()
    _run(node, link, 40, guide_until=10, gamma=0.0)  # blind from 0.95 s: commands held
    rows = _run(node, link, 3, guide_until=100, first=40, gamma=0.0)
    assert rows[0][1] == 1.0 and rows[0][4]  # omega_m unchanged (0), yet sent on the first fresh tick


def test_a_heartbeat_slower_than_the_watchdog_is_refused(cfg):
    from telehaptic.common.errors import ConfigError
    from telehaptic.configfile import load_config

    with pytest.raises(ConfigError, match="heartbeat_s = 0.5: must be below transport.watchdog_s"):
        load_config(overrides=("deadband.omega_radps=0.05", "transport.heartbeat_s=0.5"))
    uncoded = ("deadband.omega_radps=0", "deadband.guide_heading_deg=0", "transport.heartbeat_s=0.5")
    assert load_config(overrides=uncoded).transport.heartbeat_s == 0.5  # uncoded: unused
