"""The wave's playout on an ordered link that is not exact (common/playout.py, issue 14):
a simulated link with jitter and no loss, as a TCP session is, against the same link
without the playout, and a link that loses a frame."""

import pytest

from telehaptic.common.wire import WaveMsg
from telehaptic.configfile import load_config
from telehaptic.maps_io import load_map
from telehaptic.master.node import MasterNode
from telehaptic.master.operators import Autopilot
from telehaptic.session import SessionOptions, replace_section
from telehaptic.sim import run_sim
from tests.nodes import MS, HandLink

ROOT_SPARSE = "config/sparse.toml"


def _session(cfg, spec, **link):
    opts = SessionOptions(map="map2", algorithm="vfh", delay_ms=200, deadband="relative:0.2", **link)
    return run_sim(opts, cfg, spec)


@pytest.fixture(scope="module")
def runs():
    """map 2, VFH+, 200 ms and 0.5 ms of jitter, relative 0.2, the coded streams: with and
    without the playout."""
    from pathlib import Path

    cfg = load_config([Path(__file__).resolve().parents[2] / ROOT_SPARSE])
    spec = load_map("map2", cfg.robot.body_radius_m)
    off = replace_section(cfg, "transport", playout_s=0.0)
    return {
        "playout": _session(cfg, spec, jitter_ms=0.5),
        "none": _session(off, spec, jitter_ms=0.5),
        "lossy": _session(cfg, spec, jitter_ms=0.5, loss=0.01),
    }


def test_the_playout_credits_withheld_samples_and_the_waves_go_far_less_often(runs):
    """Without it nothing is credited on a jittered link, the receiver's hold decays with
    its energy budget and both waves leave their bands about 2.5 times as often."""
    on, off = runs["playout"], runs["none"]
    whole = {"used": True, "margin_ticks": 1, "late": 0, "bunched": 0, "ended": False}
    assert on["playout"]["m2s"] == on["playout"]["s2m"] == whole
    assert not off["playout"]["m2s"]["used"] and not off["playout"]["s2m"]["used"]
    for stream in ("m2s_wave", "s2m_wave"):
        assert on["streams"][stream]["sent"] < 0.65 * off["streams"][stream]["sent"], stream
    assert on["transparency_rmse_n"] < 0.7 * off["transparency_rmse_n"]  # the felt force is smoother
    for s in (on, off):
        assert s["reached_goal"] and not s["collided"]
        assert s["energy"]["forward_min_j"] >= 0.0 and s["energy"]["backward_min_j"] >= 0.0


def test_a_link_that_may_lose_frames_gets_no_playout(runs):
    s = runs["lossy"]
    assert not s["playout"]["m2s"]["used"] and not s["playout"]["s2m"]["used"]
    assert s["energy"]["forward_min_j"] >= 0.0 and s["energy"]["backward_min_j"] >= 0.0


def test_a_lost_frame_ends_the_playout_and_the_credit():
    """An ordered link that lost one frame after all (our relay's loss or outage under TCP):
    the node sees the gap in the sequence, says so once, plays what it held and credits
    nothing from then on."""
    cfg = replace_section(load_config(), "deadband", kind="relative", epsilon=0.2)
    node = MasterNode(cfg, 2, Autopilot(cfg.operator, cfg.wheel), exact_link=False, ordered_link=True)
    assert node.playout is not None and node.params.exact_link  # credits while the link is whole
    link = HandLink(exact=False)
    credited = []
    for k, seq in ((0, 1), (3, 2), (6, 4), (9, 5)):  # seq 3 never arrives
        link.put("s2m_wave", WaveMsg(9, seq, k, k * 50 * MS, (0.5,), 0.01 * (k + 1)))
        for j in range(3):
            node.tick((k + j) * 50 * MS, link)
            credited.append(node.state.recon.energy_unsent_j)
    assert credited[5] > 0.0  # tick 5: sender tick 3's sample played at 4, tick 5 credited
    assert node.playout is not None and node.playout.ended and not node.params.exact_link
    assert credited[6:] == [0.0] * 6  # the gap seen at tick 6: nothing credited since
    assert sum("credits no withheld sample" in n for n in node.inbox.notes) == 1
    assert node.report()["playout"]["ended"] is True
