import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from telehaptic.common.deadband import (
    CoderState,
    Deadband,
    VectorCoderState,
    code,
    code_vector,
    deadzone_max_angle,
    deadzone_tangent_magnitude,
    must_send,
    parse_deadband,
)

signal = st.lists(st.floats(-50, 50, allow_nan=False), min_size=1, max_size=200)
bands = st.one_of(
    st.builds(Deadband, st.just("constant"), delta=st.floats(0.0, 5.0)),
    st.builds(Deadband, st.just("relative"), epsilon=st.floats(0.0, 1.0), delta_min=st.floats(0.0, 1.0)),
    st.just(Deadband()),
)


def test_parse():
    assert parse_deadband("none") == Deadband()
    assert parse_deadband("constant:0.1", 0.01) == Deadband("constant", delta=0.1, delta_min=0.01)
    assert parse_deadband("relative:0.2").epsilon == 0.2
    for bad in ["relative", "constant:x", "relative:-1", "square:1", "none:1", "constant:nan"]:
        with pytest.raises(ValueError, match="expected none, constant:D or relative:E"):
            parse_deadband(bad)


def test_constant_deadband_hand_values():
    band = Deadband("constant", delta=0.1)
    assert not must_send(1.05, 1.0, band) and not must_send(0.91, 1.0, band)
    assert must_send(1.11, 1.0, band) and must_send(0.89, 1.0, band)  # |.| >= Delta sends
    # near the origin the sign rule of eq. 3-10 sends a sign change inside the band
    assert must_send(-0.02, 0.05, band) and not must_send(0.02, 0.05, band)


def test_relative_deadband_eq_3_11_with_floor():
    band = Deadband("relative", epsilon=0.2, delta_min=0.01)
    assert band.width(2.0) == pytest.approx(0.4)
    assert not must_send(2.39, 2.0, band) and must_send(2.41, 2.0, band)
    assert band.width(0.001) == 0.01  # Delta >= Delta_min
    assert not must_send(0.005, 0.001, band) and must_send(0.02, 0.001, band)


def test_counts_and_reduction():
    band = Deadband("relative", epsilon=0.2)
    state = CoderState()
    sent = []
    for x in [1.0, 1.1, 1.19, 1.25, 1.3, 1.45, 1.6]:
        s, state = code(state, x, band)
        sent.append(s)
    assert sent == [True, False, False, True, False, False, True]
    assert (state.samples, state.sent) == (7, 3)


@given(xs=signal, band=bands)
def test_withholds_only_inside_the_band(xs, band):
    """A coder withholds a sample only while it lies inside the band around the last value sent."""
    state = CoderState()
    for x in xs:
        last = state.last_sent
        sent, state = code(state, x, band)
        if not sent:
            assert last is not None and abs(x - last) < band.width(last) and x * last >= 0.0
        else:
            assert state.last_sent == x
    assert state.samples == len(xs) and 1 <= state.sent <= len(xs)


def test_isotropic_deadzone_eq_b_1_to_b_4():
    assert deadzone_max_angle(0.1) == pytest.approx(math.asin(0.1))  # eq. B-3
    assert deadzone_tangent_magnitude(0.1, 2.0) == pytest.approx(2 * math.cos(math.asin(0.1)))
    s = VectorCoderState()
    send, s = code_vector(s, np.array([1.0, 0.0]), 0.1)
    assert send and s.sent == 2
    # a rotation just under alpha_max at the tangent magnitude stays inside the circle ...
    a = deadzone_max_angle(0.1) * 0.99
    m = deadzone_tangent_magnitude(0.1, 1.0)
    send, s = code_vector(s, np.array([m * math.cos(a), m * math.sin(a)]), 0.1)
    assert not send
    # ... and a larger one leaves it, whatever the units of the two DoFs
    send, s = code_vector(s, np.array([math.cos(0.2), math.sin(0.2)]), 0.1)
    assert send and (s.samples, s.sent) == (6, 4)


def test_a_reference_replaces_the_last_sample_sent_in_the_band_and_the_sign_rule():
    """deadband.predict "echo" (common/echo.py): the band judges the value against what the
    receiver will predict for the tick, not against the last sample."""
    band = Deadband("constant", delta=0.1)
    _, state = code(CoderState(), 1.0, band)  # the first sample always goes
    assert code(state, 0.6, band, reference=0.62)[0] is False  # far from 1.0, near the prediction
    assert code(state, 1.0, band, reference=0.6)[0] is True  # the last sample, far from the prediction
    assert code(state, -0.01, band, reference=0.02)[0] is True  # a sign flip against the prediction
    assert code(CoderState(), 5.0, band, reference=5.0)[0] is True  # nothing sent yet: it goes
