import numpy as np
import pytest

from telehaptic.netem.delayline import DelayLine, GilbertElliott, LinkParams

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
    c = line.counters
    assert (c.sent_packets, c.delivered_packets, c.delivered_bytes) == (10, 10, 10)


def test_jitter_statistics_and_fifo():
    line = _line(delay_s=0.2, jitter_s=0.01)
    arrivals = []
    for k in range(4000):
        line.send(k * MS, k.to_bytes(2, "big"))
        for _, p in line.receive(k * MS):
            arrivals.append((k, int.from_bytes(p, "big")))
    order = [sent for _, sent in arrivals]
    assert order == sorted(order)                         # no reordering unless asked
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
    assert line.counters.lost_packets / 20000 == pytest.approx(0.1, abs=0.01)
    assert len(line.receive(10**12)) == 20000 - line.counters.lost_packets


def test_gilbert_elliott_bursts():
    ge = GilbertElliott(p_gb=0.01, p_bg=0.1)              # mean loss 0.01 / 0.11 = 9.1 %
    line = _line(burst=ge)
    lost = []
    for k in range(50000):
        lost.append(not line.send(k * MS, b"x"))
    lost = np.array(lost)
    assert lost.mean() == pytest.approx(ge.mean_loss, rel=0.15)
    runs = np.diff(np.flatnonzero(np.diff(np.concatenate([[0], lost.astype(int), [0]]))))[::2]
    assert runs.mean() == pytest.approx(1 / 0.1, rel=0.2)   # bursts last 1/p_bg packets on average


def test_outage_window_passes_nothing():
    line = _line(delay_s=0.05, outages=((1.0, 1.5),))
    sent = [line.send(k * 10 * MS, b"x") for k in range(300)]
    assert not any(sent[100:150]) and all(sent[:100]) and all(sent[150:])
    assert line.counters.outage_packets == 50


def test_params_are_checked():
    with pytest.raises(ValueError, match="loss"):
        LinkParams(loss=1.5)
    with pytest.raises(ValueError, match="outage"):
        LinkParams(outages=((2.0, 1.0),))
