import math

import pytest

from telehaptic.common.automaton import State
from telehaptic.common.wire import GuideMsg
from telehaptic.master.operators import Autopilot


def _guide(tick, gamma=0.5, phi=0.0, state=State.NO_OBSTACLE, cap=0.5):
    return GuideMsg(1, tick + 1, tick, 0, gamma, int(state), cap, 1.0, 1.0, phi, 0.0)


def test_pd_acts_once_per_guidance_sample(cfg):
    pilot = Autopilot(cfg.operator, cfg.wheel)
    s = pilot.initial()
    a1, s = pilot.act(s, _guide(0, phi=0.0), 0.0, 0.001)
    w1, hand = a1.omega_radps, a1.hand_force_n
    assert w1 == pytest.approx(3 * 0.5) and hand == pytest.approx(cfg.wheel.hand_gain_nspm * 0.5)
    # the same sample again (a 1 kHz loop between 20 Hz guidance): omega is held, no derivative spike
    for _ in range(49):
        a, s = pilot.act(s, _guide(0, phi=0.0), 0.0, 0.001)
        assert a.omega_radps == w1
    # the next sample, 50 ticks later: the derivative uses the 50 ms between the samples
    a2, s = pilot.act(s, _guide(50, phi=0.1), 0.0, 0.001)
    assert a2.omega_radps == pytest.approx(3 * 0.4 + 0.2 * (-0.1 / 0.05))


def test_lets_go_while_the_robot_has_taken_over(cfg):
    pilot = Autopilot(cfg.operator, cfg.wheel)
    s = pilot.initial()
    a, s = pilot.act(s, _guide(0, state=State.UNSAFE, gamma=math.pi), 0.0, 0.05)
    assert a.omega_radps == 0.0
    a, _ = pilot.act(pilot.initial(), None, 0.2, 0.05)
    # nothing heard: hold still
    assert a.omega_radps == 0.0 and a.hand_force_n == pytest.approx(-cfg.wheel.hand_gain_nspm * 0.2)
