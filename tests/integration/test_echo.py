"""deadband.predict "echo" (common/echo.py): the master predicts the backward wave as the echo
of its own forward wave; simulated sessions on the default profile."""

import pytest

from telehaptic.configfile import load_config
from telehaptic.drivers.sim import run_sim
from telehaptic.maps_io import load_map
from telehaptic.master import node as master_node
from telehaptic.session import SessionOptions
from telehaptic.slave import node as slave_node

# one worker runs them all: they share the module's sessions (made once)
pytestmark = pytest.mark.xdist_group("echo")

# on the dense profile (the echo needs a frame every tick, common/config.py), an ideal link (a
# link without jitter is exact: the echo's own case), VFH+'s force as generated (its low-pass is
# not the choice under test)
PROFILE = ["link.exact=ideal", "vfh.force_lowpass_s=0"]
DELAY_TICKS = 4  # 200 ms at 20 Hz


def _run(predict, map_name="map2", algorithm="prf", **link):
    cfg = load_config(overrides=[*PROFILE, f"deadband.predict={predict}"], profile="dense")
    opts = SessionOptions(map=map_name, algorithm=algorithm, delay_ms=200.0, deadband="relative:0.2", **link)
    return run_sim(opts, cfg, load_map(map_name, cfg.robot.body_radius_m))


def _passive_goal(s):
    assert s["reached_goal"] and not s["collided"]
    assert s["energy"]["forward_min_j"] >= 0.0 and s["energy"]["backward_min_j"] >= 0.0


@pytest.mark.parametrize(
    "algorithm, link",
    [("prf", {}), ("vfh", {}), ("vfh", {"jitter_ms": 0.5})],
    ids=["prf exact", "vfh exact", "vfh jitter (playouts)"],
)
def test_both_sides_predict_the_same_backward_wave(monkeypatch, algorithm, link):
    """The slave's band judges v_s against the value the master will use for that tick: the two
    predictions must be equal to the bit, the slave's tick a one-way delay (or the master's
    playout offset) before the master's, or the credit is unsound. With jitter both playouts
    line the ticks up, and the master's copy of the slave's u_s holds while nothing is lost
    (it does not then credit the ticks on such a link, the last test)."""
    slave_refs: list[float | None] = []
    master_guesses: list[tuple[int, float]] = []  # (the slave tick it is for, the prediction)
    real_code, real_predicted = slave_node.code, master_node.MasterNode._predicted

    def code(state, value, band, refresh_after=0, riding=False, reference=None):
        slave_refs.append(reference)
        return real_code(state, value, band, refresh_after, riding, reference)

    def predicted(self, wave_in):
        guess = real_predicted(self, wave_in)
        offset = DELAY_TICKS if self.playout is None else self.playout.offset
        if guess is not None and offset is not None:
            master_guesses.append((self.k - offset, guess))
        return guess

    monkeypatch.setattr(slave_node, "code", code)
    monkeypatch.setattr(master_node.MasterNode, "_predicted", predicted)
    s = _run("echo", algorithm=algorithm, **link)
    _passive_goal(s)
    assert len(master_guesses) > 0.8 * s["feedback"]["samples"]
    # bit for bit on the exact link; with playouts the slave credits its proven ticks in batches,
    # so the same energies are summed in another order (a last-digit difference at most)
    tolerance = 0.0 if not link else 1e-12
    wrong = [
        (tick, guess, slave_refs[tick]) for tick, guess in master_guesses if abs(guess - slave_refs[tick]) > tolerance
    ]
    assert not wrong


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


def test_on_a_link_that_loses_and_reorders_the_echo_stays_passive_without_credit():
    """Jitter and loss: the master's copy of the slave's u_s is a guess there, so it credits
    nothing (the ticks its playout proved withheld are forfeited) and the energy left bounds
    its output: both channels stay passive, fewer samples go, the felt force is the worse."""
    echo = _run("echo", algorithm="vfh", jitter_ms=20.0, loss=0.01)
    hold = _run("hold", algorithm="vfh", jitter_ms=20.0, loss=0.01)
    _passive_goal(echo)
    assert echo["link"]["s2m_lost"] > 0 and echo["playout"]["s2m"]["used"]
    assert echo["playout"]["s2m"]["credited"] == 0 < echo["playout"]["s2m"]["forfeited"]
    assert hold["playout"]["s2m"]["credited"] > 0
    assert echo["feedback"]["sent"] < hold["feedback"]["sent"]
    assert echo["transparency_rmse_n"] > hold["transparency_rmse_n"]
