"""The handshake and the measured clock on virtual time (issue 15 findings 3 and 8): the
distributed drivers' loop bodies over an in-process delay line, each side on its own clock."""

import pytest

from telehaptic.drivers.master_role import MasterRole
from telehaptic.drivers.nodes import tick_ns
from telehaptic.drivers.sim import SimSession, link_params
from telehaptic.drivers.slave_role import SlaveRole
from telehaptic.maps_io import load_map
from telehaptic.netem.delayline import SimLink
from telehaptic.session import SessionOptions, apply_options
from tests.configs import replace_section

S = 10**9


class End:
    """A role's end of the in-process link; the master always present."""

    def __init__(self, end):
        self.end = end

    exact = property(lambda self: self.end.exact)

    def peer_present(self):
        return True

    def peer_ended(self):
        return None

    def send(self, key, data):
        self.end.send(key, data)

    def drain(self, key):
        return self.end.drain(key)


def _session(cfg, master_clock_s, handshake=True, link_delay_ms=200.0):
    """Run map 1 with the slave's clock at 100 s and the master's at 100 + master_clock_s
    (both started together), the nodes configured for 200 ms, the link at link_delay_ms;
    the roles at the end."""
    opts = SessionOptions(map="map1", algorithm="prf", seed=3, delay_ms=200.0)
    eff, spec = apply_options(cfg, opts), load_map("map1", cfg.robot.body_radius_m)
    parts = SimSession(eff, opts, spec)
    on_link = apply_options(cfg, SessionOptions(map="map1", algorithm="prf", seed=3, delay_ms=link_delay_ms))
    link = SimLink(link_params(on_link), (parts.rngs.m2s, parts.rngs.s2m))
    t_slave, t_master = 100 * S, int((100 + master_clock_s) * S)
    slave = SlaveRole(eff, opts, spec, End(link.slave), parts.epochs[0], t_slave, t_slave, handshake=handshake)
    master = MasterRole(eff, End(link.master), parts.epochs[1], t_master, t_master, handshake=handshake)
    k = 0
    while True:
        link.advance(tick_ns(k, eff.session.rate_hz))
        going = slave.tick(k)
        master.tick(k)
        if not going:
            return slave, master
        k += 1


@pytest.mark.parametrize("skew_s", [-10.0, 0.0, 30.0])
def test_a_skewed_master_is_measured_and_obeyed(cfg, skew_s, capsys):
    slave, master = _session(cfg, skew_s)
    rep = slave.report()
    assert rep["outcome"] == "reached_goal"
    # the handshake costs about one one-way delay at the start, and nothing after it
    reference, _ = _session(cfg, 0.0, handshake=False)
    assert rep["time_s"] == pytest.approx(reference.report()["time_s"], abs=0.3)
    dt = 1.0 / cfg.session.rate_hz
    clock_s, clock_m = rep["clock"], master.report()["clock"]
    assert clock_s["offset_s"] == pytest.approx(skew_s, abs=dt) and clock_m["offset_s"] == pytest.approx(
        -skew_s, abs=dt
    )
    assert clock_s["rtt_s"] == pytest.approx(0.4, abs=2 * dt)  # 200 ms each way, a tick of each side's drain
    assert clock_s["old_frames"] == 0 and rep["frames"]["rejected"] == 0
    log = capsys.readouterr().err
    assert ("clock is" in log) == (skew_s != 0.0)  # one line each side for a skew, none without


def test_a_delay_beyond_the_age_bound_moves_nothing(cfg, capsys):
    """2.5 s each way from the first frame (a relay told to delay before the session; issue 15
    finding 2): the handshake measures the round trip, every command arrives 2.5 s old, past
    the bound (0.7 s at 200 ms), and the robot does not move; the log says why."""
    short = replace_section(cfg, "session", time_limit_s=12.0)
    slave, master = _session(short, 0.0, link_delay_ms=2500.0)
    rep = slave.report()
    assert rep["path_length_m"] == 0.0 and rep["first_cmd_sent_ns"] is None
    assert rep["clock"]["rtt_s"] == pytest.approx(5.0, abs=0.1) and rep["clock"]["old_frames"] > 100
    assert master.report()["clock"]["old_frames"] > 100  # the guidance too: the operator is blind
    assert "the master's frames arrive 2.50 s old (bound 0.7 s" in capsys.readouterr().err
