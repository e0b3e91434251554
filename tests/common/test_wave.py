import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from telehaptic.common.wave import master_decode_force, master_encode, slave_decode_velocity, slave_encode, wave_power

finite = st.floats(-1e3, 1e3, allow_nan=False)
impedance = st.floats(0.01, 1e3)


def test_hand_values_b_10():
    # sqrt(2b) = sqrt(20) = 4.4721
    assert master_encode(0.5, 1.0, 10.0) == pytest.approx((1.0 + 5.0) / math.sqrt(20))
    assert slave_encode(0.5, 1.0, 10.0) == pytest.approx((5.0 - 1.0) / math.sqrt(20))
    assert master_decode_force(0.5, 4.0 / math.sqrt(20), 10.0) == pytest.approx(1.0)
    assert slave_decode_velocity(6.0 / math.sqrt(20), 1.0, 10.0) == pytest.approx(0.5)


@given(xdot=finite, force=finite, b=impedance)
def test_zero_delay_round_trip(xdot, force, b):
    """With no delay and no coding the far side decodes what the near side put in."""
    u = master_encode(xdot, force, b)
    assert slave_decode_velocity(u, force, b) == pytest.approx(xdot, rel=1e-9, abs=1e-9)
    v = slave_encode(xdot, force, b)
    assert master_decode_force(xdot, v, b) == pytest.approx(force, rel=1e-9, abs=1e-9)


@given(xdot=finite, force=finite, b=impedance)
def test_port_power_is_wave_power(xdot, force, b):
    """F xdot = u^2/2 - v^2/2 at the master port (eq. 2-50): the transform preserves power."""
    u = master_encode(xdot, force, b)
    v = (b * xdot - force) / math.sqrt(2 * b)  # v_m of eq. 3-7
    assert wave_power(u, v) == pytest.approx(force * xdot, rel=1e-7, abs=1e-6)


def test_per_dof_arrays():
    xdot, force = np.array([0.5, -0.2]), np.array([1.0, 0.3])
    u = master_encode(xdot, force, 10.0)
    assert slave_decode_velocity(u, force, 10.0) == pytest.approx(xdot)
