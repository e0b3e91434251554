"""deadband.predict "echo" (common/echo.py): the backward wave as the echo of u_s, less what
the force took at the last sample, or the sample held."""

from telehaptic.common import wave
from telehaptic.common.echo import residual


def test_the_prediction_carries_the_force_s_share_onto_the_new_forward_wave():
    b, force = 10.0, 0.4
    u_then, u_now = 0.8, 1.1
    v_then = wave.slave_encode(wave.slave_decode_velocity(u_then, force, b), force, b)  # eq. 3-7
    v_now = wave.slave_encode(wave.slave_decode_velocity(u_now, force, b), force, b)
    sample = residual(120, u_then, v_then)
    assert abs(sample.predict(u_now) - v_now) < 1e-12  # the same force: the echo predicts it exactly


def test_without_a_reference_or_a_known_u_s_the_sample_is_held():
    held = residual(None, 0.9, 0.5)  # a cap held the speed: v_s was no echo of u_s
    assert held.predict(1.3) == 0.5
    assert residual(7, 0.9, 0.5).predict(None) == 0.5  # the master cannot tell u_s: the hold
    assert residual(7, None, 0.5).predict(1.3) == 0.5
