"""The wave's playout on a link that is not exact (common/playout.py): simulated links with
jitter, with and without loss, against the same links without the playout, and a node fed by
hand whose sender goes quiet."""

import pytest

from telehaptic.common.wire import GuideMsg, WaveMsg
from telehaptic.configfile import load_config
from telehaptic.drivers.sim import run_sim
from telehaptic.maps_io import load_map
from telehaptic.master.node import MasterNode
from telehaptic.master.operators import Autopilot
from telehaptic.session import SessionOptions
from tests.configs import replace_section
from tests.nodes import MS, HandLink

# one worker runs them all: they share the module's sessions (made once)
pytestmark = pytest.mark.xdist_group("playout")


def _session(cfg, **link):
    opts = SessionOptions(map="map2", algorithm="vfh", delay_ms=200, deadband="relative:0.2", **link)
    return run_sim(opts, cfg, load_map("map2", cfg.robot.body_radius_m))


def _off(cfg):
    return replace_section(cfg, "transport", playout_s=0.0)


@pytest.fixture(scope="module")
def runs():
    """map 2, VFH+, 200 ms, relative 0.2: with and without the playout."""
    cfg, dense = load_config(), load_config(profile="dense")
    return {
        "dense": _session(dense, jitter_ms=0.5),
        "dense none": _session(_off(dense), jitter_ms=0.5),
        "default": _session(cfg, jitter_ms=0.5),
        "default none": _session(_off(cfg), jitter_ms=0.5),
        "lossy": _session(cfg, jitter_ms=20.0, loss=0.01),
        "lossy none": _session(_off(cfg), jitter_ms=20.0, loss=0.01),
    }


def _passive(s):
    assert s["reached_goal"] and not s["collided"]
    assert s["energy"]["forward_min_j"] >= 0.0 and s["energy"]["backward_min_j"] >= 0.0


@pytest.mark.parametrize("name", ["dense", "default"])
def test_the_playout_credits_proven_withheld_samples_and_the_waves_go_far_less_often(runs, name):
    """Without it nothing is credited on such a link, the receiver's hold decays with its
    energy budget and both waves leave their bands about twice as often."""
    on, off = runs[name], runs[f"{name} none"]
    for direction in ("m2s", "s2m"):
        assert on["playout"][direction]["used"] and on["playout"][direction]["credited"] > 300
        assert not off["playout"][direction]["used"]
    for stream in ("m2s_wave", "s2m_wave"):
        assert on["streams"][stream]["sent"] < 0.7 * off["streams"][stream]["sent"], stream
    assert on["transparency_rmse_n"] < 0.75 * off["transparency_rmse_n"]  # the felt force is smoother
    _passive(on)
    _passive(off)


def test_on_a_lossy_link_each_gap_costs_its_credit_until_the_next_sample(runs):
    """1 % loss and 20 ms of jitter: after each gap nothing is credited until a sample from
    beyond it plays (common/playout.py), so the saving is much smaller than on the jittered
    link (73 / 92 wave samples against 83 / 90 without the playout; 40 / 50 when a gap's
    credit resumed at once, which was not passive on a reordering link), but the felt
    force is still the closer (0.56 N against 0.63 N)."""
    on, off = runs["lossy"], runs["lossy none"]
    for direction in ("m2s", "s2m"):
        assert on["playout"][direction]["credited"] > 300 and on["playout"][direction]["forfeited"] > 10
    assert on["streams"]["m2s_wave"]["sent"] < off["streams"]["m2s_wave"]["sent"]
    assert on["transparency_rmse_n"] < 0.95 * off["transparency_rmse_n"]
    _passive(on)
    _passive(off)


def test_the_margin_waits_for_the_proof(runs):
    """A frame every tick (--profile dense) proves a withheld tick at once: one tick of margin at
    20 Hz. With the command and guidance coded (the default) a frame may come only as the 0.2 s
    heartbeat."""
    assert runs["dense"]["playout"]["s2m"]["margin_ticks"] == 1
    assert runs["default"]["playout"]["s2m"]["margin_ticks"] == 4
    lossy = runs["lossy"]["playout"]
    assert lossy["m2s"]["forfeited"] + lossy["s2m"]["forfeited"] > 0  # credit lost with the frames


def test_a_sender_gone_quiet_is_credited_nothing_until_it_is_heard_again():
    """A master fed by hand: a sample at the slave's tick 0, guidance frames (no wave) at
    ticks 1-5, then nothing for 40 ticks (a stalled slave), then its tick 6. The ticks the
    frames proved are credited as they play; the quiet ones are not (before the playout's
    proof, a 2 s SIGSTOP of the slave gave the master -0.58 J)."""
    # a frame every tick (--profile dense): a margin of one tick
    cfg = replace_section(load_config(profile="dense"), "deadband", kind="relative", epsilon=0.2)
    cfg = replace_section(cfg, "operator", heading="measured")
    node = MasterNode(cfg, 2, Autopilot(cfg.operator, cfg.wheel), exact_link=False)
    assert node.playout is not None and not node.params.exact_link
    link = HandLink(exact=False)

    def guide(tick, at=None):  # a stalled sender's next tick is stamped with its present
        return GuideMsg(9, tick + 1, tick, (tick if at is None else at) * 50 * MS, 0.0, 0, 0.5, 1.0, 1.0, 0.0, 0.0)

    link.put("s2m_wave", WaveMsg(9, 1, 0, 0, (0.8,), 0.02))
    link.put("s2m_guide", guide(0))
    credit = []
    for k in range(60):
        if 1 <= k <= 5:
            link.put("s2m_guide", guide(k))
        if k == 46:
            link.put("s2m_guide", guide(6, at=k))
        node.tick(k * 50 * MS, link)
        credit.append(node.state.recon.energy_unsent_j)
    step = credit[2]
    assert step > 0.0  # tick 2 plays the slave's tick 1, proven by its frame
    assert credit[6] == pytest.approx(5 * step)  # its ticks 1-5, one credit each
    assert credit[45] == credit[6]  # quiet: nothing more, however long
    assert credit[46] == credit[59] == pytest.approx(6 * step)  # its tick 6, and no more


@pytest.mark.parametrize(
    ("seed", "map_name", "algorithm", "loss"),
    [(3, "map2", "vfh", 0.01), (22, "map3", "vfh", 0.03), (28, "map2", "prf", 0.05)],
)
def test_a_reordering_link_credits_nothing_at_a_hold_a_gap_may_have_replaced(seed, map_name, algorithm, loss):
    """1 s one way, 30 ms of jitter that reorders frames as the relay does over UDP, and
    loss: a frame overtaken is refused (a gap), and the sample it may have held is the one
    the sender's band withheld the next ticks about. Crediting them at the value held here
    took these runs below 0 J (-0.005 / -0.097 / -0.020 J; 9 of 90 such runs, and one
    `telehaptic run` over UDP at -0.008 J); no credit until a sample from beyond the gap
    has played keeps every one passive."""
    cfg = load_config(overrides=("operator.heading=local", "link.reorder=true"))
    opts = SessionOptions(
        map=map_name, algorithm=algorithm, seed=seed, delay_ms=1000, jitter_ms=30.0, loss=loss, deadband="relative:0.2"
    )
    s = run_sim(opts, cfg, load_map(map_name, cfg.robot.body_radius_m))
    _passive(s)
    assert s["playout"]["s2m"]["forfeited"] > 0 and s["playout"]["s2m"]["credited"] > 0  # gaps, and credit still
