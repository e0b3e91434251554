import numpy as np
import pytest

from telehaptic.netem.delayline import DelayLine, Fault, GilbertElliott, LinkParams, SimLink, outage_faults

MS = 1_000_000


def _line(**kw):
    return DelayLine(LinkParams(**kw), np.random.default_rng(7))


def test_fixed_delay_is_exact_and_in_order():
    line = _line(delay_s=0.2)
    for k in range(10):
        line.send(k * 50 * MS, bytes([k]), "wave")
    assert line.receive(199 * MS) == []
    assert line.receive(200 * MS) == [("wave", b"\x00")]
    assert [p[0] for _, p in line.receive(650 * MS)] == [1, 2, 3, 4, 5, 6, 7, 8, 9]
    assert (line.counters.packets_in, line.delivered_packets, line.delivered_bytes) == (10, 10, 10)


def test_jitter_statistics_and_fifo():
    line = _line(delay_s=0.2, jitter_s=0.01)
    arrivals = []
    for k in range(4000):
        line.send(k * MS, k.to_bytes(2, "big"))
        for _, p in line.receive(k * MS):
            arrivals.append((k, int.from_bytes(p, "big")))
    order = [sent for _, sent in arrivals]
    assert order == sorted(order)  # no reordering unless asked
    line2 = _line(delay_s=0.2, jitter_s=0.01, reorder=True)
    delays = []
    for k in range(4000):
        line2.send(k * MS, k.to_bytes(2, "big"))
    for t in range(0, 5000):
        for _, p in line2.receive(t * MS):
            delays.append(t - int.from_bytes(p, "big"))
    delays = np.array(delays)
    assert delays.mean() == pytest.approx(200, abs=1.0) and delays.std() == pytest.approx(10, rel=0.1)


def test_bernoulli_loss_rate():
    line = _line(loss=0.1)
    for k in range(20000):
        line.send(k * MS, b"x")
    assert line.counters.lost / 20000 == pytest.approx(0.1, abs=0.01)
    assert len(line.receive(10**12)) == 20000 - line.counters.lost


def test_gilbert_elliott_bursts():
    ge = GilbertElliott(p_gb=0.01, p_bg=0.1)  # mean loss 0.01 / 0.11 = 9.1 %
    line = _line(burst=ge)
    lost = []
    for k in range(50000):
        lost.append(not line.send(k * MS, b"x"))
    lost = np.array(lost)
    assert lost.mean() == pytest.approx(ge.mean_loss, rel=0.15)
    runs = np.diff(np.flatnonzero(np.diff(np.concatenate([[0], lost.astype(int), [0]]))))[::2]
    assert runs.mean() == pytest.approx(1 / 0.1, rel=0.2)  # bursts last 1/p_bg packets on average


def _sim_link(faults, **kw):
    return SimLink(LinkParams(**kw), (np.random.default_rng(1), np.random.default_rng(2)), faults)


def test_outage_window_passes_nothing_in_either_direction():
    link = _sim_link(outage_faults(((1.0, 1.5),)), delay_s=0.05)
    got = {"m2s": [], "s2m": []}
    for k in range(300):
        link.advance(k * 10 * MS)
        link.master.send("m2s_wave", bytes([k % 256]))
        link.slave.send("s2m_wave", bytes([k % 256]))
        got["s2m"] += link.master.drain("s2m_wave")
        got["m2s"] += link.slave.drain("m2s_wave")
    for d in ("m2s", "s2m"):
        assert [p[0] for p in got[d]] == [k % 256 for k in range(295) if not 100 <= k < 150]
        assert link.lines[d].counters.held_in_outage == 50
    assert not link.exact  # a faulty link: the reconstruction credits nothing


def test_a_delay_step_and_a_one_way_outage_apply_on_virtual_time():
    link = _sim_link([Fault.of(1.0, "m2s", delay_s=0.5), Fault.of(2.0, "s2m", outage=True)], delay_s=0.1)
    arrivals = {"m2s": [], "s2m": []}
    for k in range(400):
        t = k * 10 * MS
        link.advance(t)
        link.master.send("m2s_cmd", t.to_bytes(8, "big"))
        link.slave.send("s2m_guide", t.to_bytes(8, "big"))
        arrivals["m2s"] += [(t - int.from_bytes(p, "big")) // MS for p in link.slave.drain("m2s_cmd")]
        arrivals["s2m"] += [int.from_bytes(p, "big") // MS for p in link.master.drain("s2m_guide")]
    assert set(arrivals["m2s"][:80]) == {100} and set(arrivals["m2s"][-100:]) == {500}  # the step, in order
    assert max(arrivals["s2m"]) < 2000  # nothing sent after 2 s


def test_a_rate_cap_spaces_the_packets():
    line = _line(rate_bps=8000.0)  # 1 byte per ms
    for _ in range(10):
        line.send(0, bytes(100))
    assert [t for t, *_ in sorted(line._queue)] == [100 * MS * (k + 1) for k in range(10)]


def test_an_exact_link_is_only_a_constant_delay():
    assert LinkParams(delay_s=0.2).exact and _sim_link([], delay_s=0.2).exact
    for kw in (
        {"jitter_s": 0.01},
        {"loss": 0.01},
        {"rate_bps": 1e6},
        {"duplicate": 0.1},
        {"burst": GilbertElliott(0.1, 0.1)},
    ):
        assert not LinkParams(**kw).exact


def test_params_are_checked():
    with pytest.raises(ValueError, match="loss"):
        LinkParams(loss=1.5)
    with pytest.raises(ValueError, match="direction"):
        Fault.of(1.0, "sideways", outage=True)
