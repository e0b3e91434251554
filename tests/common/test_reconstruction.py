from collections import deque

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from telehaptic.common.deadband import CoderState, Deadband, code
from telehaptic.common.reconstruction import ChannelEnergy, ReconState, modified_hls, reconstruct

DT = 0.05
signal = st.lists(st.floats(-20, 20, allow_nan=False), min_size=1, max_size=150)
bands = st.one_of(
    st.builds(Deadband, st.just("constant"), delta=st.floats(0.0, 3.0)),
    st.builds(Deadband, st.just("relative"), epsilon=st.floats(0.0, 0.9), delta_min=st.floats(0.0, 0.5)),
)


def test_modified_hls_eq_3_15_clamped():
    band = Deadband("constant", delta=0.1)
    assert modified_hls(1.0, band) == pytest.approx(0.9)
    assert modified_hls(-1.0, band) == pytest.approx(-0.9)
    assert modified_hls(0.05, band) == 0.0  # never flips sign (would add energy)
    assert modified_hls(2.0, Deadband("relative", epsilon=0.2)) == pytest.approx(1.6)


def run_channel(xs, band, strategy, delay_ticks=0):
    """Coder -> fixed delay -> reconstruction; returns the true channel energy after each tick."""
    coder, recon, energy = CoderState(), ReconState(), ChannelEnergy()
    line = deque([None] * delay_ticks)
    sent_energy = 0.0
    trace = []
    for x in xs:
        sent_energy += 0.5 * x * x * DT
        send, coder = code(coder, x, band)
        line.append((x, sent_energy) if send else None)
        out, recon = reconstruct(recon, line.popleft(), DT, band, strategy)
        energy = energy.step(x, out, DT)
        trace.append((energy.energy_j, recon))
    return trace


@settings(max_examples=200)
@given(xs=signal, band=bands, delay=st.integers(0, 6))
def test_modified_hls_keeps_energy_non_negative(xs, band, delay):
    """Any input, any deadband: coder + modified HLS keeps E of eq. 3-18 >= 0 at every instant."""
    for e, _ in run_channel(xs, band, "modified_hls", delay):
        assert e >= -1e-9


@settings(max_examples=200)
@given(xs=signal, band=bands, delay=st.integers(0, 6))
def test_supervisor_keeps_energy_non_negative(xs, band, delay):
    """The supervisor of eq. 3-13 holds the last sample only while that keeps E >= 0."""
    for e, recon in run_channel(xs, band, "supervised", delay):
        assert e >= -1e-9
        assert recon.energy_estimate_j >= -1e-9
        assert e >= recon.energy_estimate_j - 1e-9  # the estimate is a lower bound


@settings(max_examples=200)
@given(xs=signal, band=bands, delay=st.integers(0, 6), data=st.data())
def test_a_prediction_both_sides_share_keeps_energy_non_negative(xs, band, delay, data):
    """deadband.predict "echo" (common/echo.py): whatever the prediction, when the sender's band
    judges against the same value the receiver will use, the credit of eq. 3-13 (the least
    |u| in the band around the prediction) keeps the true channel energy >= 0."""
    guesses = data.draw(st.lists(st.floats(-20, 20, allow_nan=False), min_size=len(xs), max_size=len(xs)))
    coder, recon, energy = CoderState(), ReconState(), ChannelEnergy()
    line = deque([None] * delay)
    sent_energy = 0.0
    for k, x in enumerate(xs):
        sent_energy += 0.5 * x * x * DT
        send, coder = code(coder, x, band, reference=guesses[k])
        line.append((x, sent_energy) if send else None)
        # the receiver's tick k carries the sender's tick k - delay: the prediction made for it
        guess = guesses[k - delay] if k >= delay else None
        out, recon = reconstruct(recon, line.popleft(), DT, band, "supervised", True, guess)
        energy = energy.step(x, out, DT)
        assert energy.energy_j >= -1e-9
        assert energy.energy_j >= recon.energy_estimate_j - 1e-9


def test_plain_hls_can_create_energy():
    """Why the supervisor exists: holding a large sample while the input fell creates energy."""
    band = Deadband("constant", delta=1.0)
    xs = [3.0] + [2.05] * 20
    assert min(e for e, _ in run_channel(xs, band, "hls")) < 0.0
    assert min(e for e, _ in run_channel(xs, band, "supervised")) >= 0.0


def test_supervisor_uses_hls_when_energy_allows():
    """Withheld samples that carried more energy than their reconstruction leave a margin,
    reported with the next sample; the supervisor then holds the last sample (HLS)."""
    band = Deadband("constant", delta=1.0)
    xs = [3.0, 3.9, 3.95, 3.9, 4.2, 4.0, 4.1, 3.9]  # 4.2 is sent (|4.2 - 3.0| >= 1)
    trace = run_channel(xs, band, "supervised")
    assert [r.passive_ticks for _, r in trace] == [0, 1, 2, 3, 3, 3, 3, 3]
    assert trace[-1][0] > 0.0


def test_received_value_passes_through():
    out, s = reconstruct(ReconState(), (1.5, 0.05625), DT, Deadband("constant", delta=0.1))
    assert out == 1.5 and s.last_value == 1.5 and s.energy_estimate_j == pytest.approx(0.0)


@settings(max_examples=200)
@given(xs=signal, delays=st.lists(st.integers(0, 5), min_size=150, max_size=150), data=st.data())
def test_no_deadband_stays_passive_under_variable_delay(xs, delays, data):
    """Without a deadband, late samples (a delay that varies per sample, FIFO) are not taken for
    withheld ones: the supervisor keeps the true channel energy >= 0 whatever the timing."""
    band = Deadband()
    recon, energy = ReconState(), ChannelEnergy()
    arrivals: dict[int, list] = {}
    sent_energy, last_arrival = 0.0, 0
    for k, x in enumerate(xs):
        sent_energy += 0.5 * x * x * DT
        last_arrival = max(last_arrival, k + delays[k])  # FIFO: never overtakes
        arrivals.setdefault(last_arrival, []).append((x, sent_energy))
        got = arrivals.pop(k, [])
        out, recon = reconstruct(recon, got[-1] if got else None, DT, band, "supervised")
        energy = energy.step(x, out, DT)
        assert energy.energy_j >= -1e-9


@settings(max_examples=200)
@given(
    xs=signal,
    band=bands,
    delays=st.lists(st.integers(0, 4), min_size=150, max_size=150),
    lost=st.lists(st.booleans(), min_size=150, max_size=150),
)
def test_without_credit_passive_under_loss_and_jitter(xs, band, delays, lost):
    """A deadband coder on a link that loses and bunches samples: with credit_unsent=False the
    supervisor keeps the true channel energy >= 0 (a lost sample is never taken for a withheld one)."""
    coder, recon, energy = CoderState(), ReconState(), ChannelEnergy()
    arrivals: dict[int, list] = {}
    sent_energy, last_arrival = 0.0, 0
    for k, x in enumerate(xs):
        sent_energy += 0.5 * x * x * DT
        send, coder = code(coder, x, band)
        if send and not lost[k]:
            last_arrival = max(last_arrival, k + delays[k])
            arrivals.setdefault(last_arrival, []).append((x, sent_energy))
        got = arrivals.pop(k, [])
        out, recon = reconstruct(recon, got[-1] if got else None, DT, band, "supervised", credit_unsent=False)
        energy = energy.step(x, out, DT)
        assert energy.energy_j >= -1e-9
