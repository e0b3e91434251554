"""A person's hand off the wheel stops the robot on the robot's side (issue 18, protocol 7):
the master's command says `released` the tick the dead-man lets go, and the slave stops over
the watchdog's ramp, one one-way delay later; before, the stop waited for the wheel's rest
to come back through the wave (2.9 s after the let-go at 200 ms, 5.3 s at 500 ms)."""

from dataclasses import replace

import pytest

from telehaptic.drivers.sim import Trace, run_sim
from telehaptic.maps_io import load_map
from telehaptic.master.keys import InputTrack
from telehaptic.master.operators import HandInput
from telehaptic.session import SessionOptions

PUSH, LET_GO, AGAIN, LET_GO_AGAIN = 0, 200, 260, 400  # ticks at 20 Hz


@pytest.fixture(scope="module")
def specs(cfg):
    return {"map1": load_map("map1", cfg.robot.body_radius_m)}


@pytest.mark.parametrize("delay_ms", [0.0, 200.0, 500.0])
def test_letting_go_stops_the_robot_a_one_way_delay_and_a_ramp_later(cfg, specs, delay_ms):
    track = InputTrack(((PUSH, 1.0, 0.0), (LET_GO, 0.0, 0.0), (AGAIN, 1.0, 0.0), (LET_GO_AGAIN, 0.0, 0.0)))
    trace = Trace()
    opts = SessionOptions(map="map1", operator="replay", delay_ms=delay_ms, time_limit_s=25.0)
    summary = run_sim(opts, cfg, specs["map1"], trace, replay=track)
    v, rate = trace.v_mps, 20.0
    bound = int((delay_ms / 1000.0 + cfg.transport.watchdog_ramp_s) * rate) + 2  # + a tick each way
    for released, next_push in ((LET_GO, AGAIN), (LET_GO_AGAIN, len(v))):
        assert v[released - 1] > 0.45  # under way at the let-go
        assert max(abs(x) for x in v[released + bound : next_push]) < 0.01, (released, v[released : released + bound])
    assert max(v[AGAIN:LET_GO_AGAIN]) > 0.45  # the hand back on: the robot drives again
    assert summary["energy"]["forward_min_j"] >= 0.0 and summary["energy"]["backward_min_j"] >= 0.0


@pytest.mark.parametrize("hand", [None, HandInput(0.0, 0.0), HandInput(0.0, 0.5)])
def test_only_a_hand_off_the_wheel_is_sent_as_let_go(cfg, hand):
    """The autopilot (no hand) never lets go, nor does a hand that only turns; all zero does."""
    from telehaptic.common.wire import M2S, CmdMsg, decode_frame
    from telehaptic.master.node import MasterNode
    from telehaptic.master.operators import make_operator
    from tests.nodes import HandLink, guide

    kind = "autopilot" if hand is None else "keyboard"
    operator = make_operator(replace(cfg.operator, kind=kind), cfg.wheel, cfg.robot, 0.5)
    node, link = MasterNode(cfg, 1, operator, True), HandLink()
    for k in range(40):
        link.put("s2m_guide", guide(k + 1, k * 50_000_000))  # the guidance keeps coming: commands go
        node.tick(k * 50_000_000, link, hand)
    cmds = [p for _, data in link.sent for p in decode_frame(data, M2S).parts if isinstance(p, CmdMsg)]
    assert cmds and all(c.released == (hand == HandInput()) for c in cmds)
