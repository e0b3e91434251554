"""One node per side: the simulated driver and the distributed drivers (the slave and
master processes' loop bodies) run the same nodes, so the same seed, map and options
give the same messages, byte for byte, and the same trajectory."""

import pytest

from telehaptic.drivers.master_role import MasterRole
from telehaptic.drivers.nodes import tick_ns
from telehaptic.drivers.sim import SimSession, Trace, link_params, run_sim
from telehaptic.drivers.slave_role import SlaveRole
from telehaptic.maps_io import load_map
from telehaptic.netem.delayline import SimLink
from telehaptic.session import SessionOptions, apply_options


class Recorder:
    """A link end that keeps every (tick, stream, bytes) sent through it."""

    def __init__(self, end, log, clock):
        self.end, self.log, self.clock = end, log, clock

    @property
    def exact(self):
        return self.end.exact

    def peer_present(self):
        return True

    def peer_ended(self):
        return None

    def send(self, stream, data):
        self.log.append((self.clock.now_ns, stream, data))
        self.end.send(stream, data)

    def drain(self, stream):
        return self.end.drain(stream)


def _simulated(cfg, opts, spec):
    sent = []
    trace = Trace()
    holder = {}

    def links(master_end, slave_end):
        link = master_end._link
        holder["link"] = link
        return Recorder(master_end, sent, link), Recorder(slave_end, sent, link)

    summary = run_sim(opts, cfg, spec, trace, links=links)
    return sent, trace, summary


def _distributed_over_an_exact_in_process_link(cfg, opts, spec):
    eff = apply_options(cfg, opts)
    parts = SimSession(eff, opts, spec)  # the same seed's generators and epochs
    link = SimLink(link_params(eff), (parts.rngs.m2s, parts.rngs.s2m))
    sent = []
    # one clock, as in `sim`: no handshake (tests/integration/test_handshake.py has it)
    slave_end, master_end = Recorder(link.slave, sent, link), Recorder(link.master, sent, link)
    slave = SlaveRole(eff, opts, spec, slave_end, parts.epochs[0], t0_ns=0, start_ns=0, handshake=False)
    master = MasterRole(eff, master_end, parts.epochs[1], t0_ns=0, start_ns=0, handshake=False)
    poses = []
    k = 0
    while True:
        link.advance(tick_ns(k, eff.session.rate_hz))
        going = slave.tick(k)
        master.tick(k)
        poses.append(slave.plant.pose)
        if not going:
            return sent, poses, slave
        k += 1


@pytest.mark.parametrize(
    "opts",
    [
        SessionOptions(map="map1", algorithm="prf", seed=2, delay_ms=200.0),
        SessionOptions(map="map2", algorithm="vfh", seed=5, delay_ms=200.0, deadband="relative:0.2", noise_m=0.05),
        SessionOptions(map="map3", algorithm="prf", seed=1, delay_ms=100.0, deadband="constant:0.1"),
    ],
    ids=["map1-prf-200ms", "map2-vfh-relative-noise", "map3-prf-constant"],
)
def test_the_same_messages_and_trajectory_from_both_drivers(cfg, opts):
    spec = load_map(opts.map, cfg.robot.body_radius_m)
    sim_sent, trace, summary = _simulated(cfg, opts, spec)
    dist_sent, poses, slave = _distributed_over_an_exact_in_process_link(cfg, opts, spec)
    assert summary["reached_goal"] and slave.plant.outcome == "reached_goal"
    # frames: one a tick each way at most, and at least the heartbeat each way
    assert len(sim_sent) >= 2 * summary["time_s"] / cfg.transport.heartbeat_s
    assert dist_sent == sim_sent  # every message, byte for byte, in order
    assert [(p.x_m, p.y_m, p.phi_rad) for p in poses] == list(zip(trace.x_m, trace.y_m, trace.phi_rad, strict=True))
    for stream in ("s2m_wave", "s2m_guide"):
        samples, sent, _ = slave.report()["tally"][stream]
        assert (samples, sent) == (summary["streams"][stream]["samples"], summary["streams"][stream]["sent"])
