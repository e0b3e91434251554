"""The master node on an injected clock: the feedback watchdog (a blind operator lets go:
latch -> ramp -> zero on the guidance's age, then the commands are held so that the
slave's own watchdog stops the robot), and the felt-force observer."""

import pytest

from telehaptic.master.node import MasterNode
from telehaptic.master.operators import Autopilot
from tests.nodes import MS, HandLink, guide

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


def test_wave_refresh_only_on_a_link_that_may_lose_samples(cfg):
    from telehaptic.session import replace_section

    banded = replace_section(cfg, "deadband", kind="relative")
    for exact, expect in ((True, 1), (False, 100 // 20)):
        node, link = MasterNode(banded, 2, Autopilot(cfg.operator, cfg.wheel), exact), HandLink(exact)
        for k in range(100):  # no guidance: the wheel rests, u_m stays 0
            node.tick(k * DT_NS, link)
        assert link.count("m2s_wave") == expect, exact  # refresh every 1 s = 20 ticks
