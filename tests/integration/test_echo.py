"""deadband.predict "echo" (common/echo.py, issue 13): the master predicts the backward wave
as the echo of its own forward wave; simulated sessions on our profile."""

import pytest

from telehaptic.configfile import load_config
from telehaptic.maps_io import load_map
from telehaptic.master import node as master_node
from telehaptic.session import SessionOptions
from telehaptic.sim import run_sim
from telehaptic.slave import node as slave_node

# config/experiments/ours.toml's profile without the choice under test
PROFILE = [
    "operator.heading=measured",
    "deadband.directions=both",
    "transport.wave_refresh_links=all",
    "transport.wave_refresh_s=2.0",
    "automaton.unsafe=spin",
    "sonar.median_window=3",
]
DELAY_TICKS = 4  # 200 ms at 20 Hz


def _run(predict, map_name="map2", algorithm="prf", **link):
    cfg = load_config(overrides=[*PROFILE, f"deadband.predict={predict}"])
    opts = SessionOptions(map=map_name, algorithm=algorithm, delay_ms=200.0, deadband="relative:0.2", **link)
    return run_sim(opts, cfg, load_map(map_name, cfg.robot.body_radius_m))


def _passive_goal(s):
    assert s["reached_goal"] and not s["collided"]
    assert s["energy"]["forward_min_j"] >= 0.0 and s["energy"]["backward_min_j"] >= 0.0


@pytest.mark.parametrize("algorithm", ["prf", "vfh"])
def test_on_an_exact_link_both_sides_predict_the_same_backward_wave(monkeypatch, algorithm):
    """The slave's band judges v_s against the value the master will use for that tick: the
    two predictions must be equal to the bit, one way delay apart, or the credit is unsound."""
    slave_refs: list[float | None] = []
    master_guesses: dict[int, float | None] = {}
    real_code, real_predicted = slave_node.code, master_node.MasterNode._predicted

    def code(state, value, band, refresh_after=0, riding=False, reference=None):
        slave_refs.append(reference)
        return real_code(state, value, band, refresh_after, riding, reference)

    def predicted(self, wave_in):
        master_guesses[self.k] = real_predicted(self, wave_in)
        return master_guesses[self.k]

    monkeypatch.setattr(slave_node, "code", code)
    monkeypatch.setattr(master_node.MasterNode, "_predicted", predicted)
    s = _run("echo", algorithm=algorithm)
    _passive_goal(s)
    compared = [(guess, slave_refs[k - DELAY_TICKS]) for k, guess in master_guesses.items() if guess is not None]
    assert len(compared) > 0.8 * s["feedback"]["samples"]
    assert all(guess == theirs for guess, theirs in compared)


@pytest.fixture(scope="module")
def pair():
    return {predict: _run(predict) for predict in ("hold", "echo")}


def test_the_echo_leaves_the_operator_s_own_acceleration_unsent(pair):
    """Map 2, PRF, 200 ms, relative 0.2: under the hold most backward samples carried the
    operator's own re-accelerations back to him; the echo predicts them."""
    hold, echo = pair["hold"], pair["echo"]
    _passive_goal(hold)
    _passive_goal(echo)
    assert echo["feedback"]["sent"] < 0.75 * hold["feedback"]["sent"]
    assert echo["feedback"]["reduction_pct"] >= 95.0 > hold["feedback"]["reduction_pct"]
    assert echo["time_s"] <= 1.05 * hold["time_s"]
    assert echo["transparency_rmse_n"] <= 1.02 * hold["transparency_rmse_n"]  # and the felt force no worse


def test_on_a_link_that_loses_and_reorders_the_echo_stays_passive():
    """Jitter and loss: the master's u_s is a guess there and it credits nothing; the energy
    left bounds its output and both channels stay passive."""
    s = _run("echo", algorithm="vfh", jitter_ms=20.0, loss=0.01)
    _passive_goal(s)
    assert s["link"]["s2m_lost"] > 0 and s["playout"]["s2m"]["used"]
