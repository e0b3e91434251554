"""master/echo.py: the master works out the slave's u_s from its own samples, tick by tick."""

import random

from telehaptic.common.deadband import CoderState, Deadband, code
from telehaptic.common.reconstruction import ReconState, reconstruct
from telehaptic.master.echo import ForwardMirror

DT = 0.05
BAND = Deadband("relative", epsilon=0.2, delta_min=0.01)


def test_the_mirror_reconstructs_what_the_slave_reconstructs():
    """The slave's tick whose forward stream is at master tick r has every sample sent up to r
    (an exact link); the mirror runs the same eq. 3-12 ... 3-15 on the same samples."""
    rng = random.Random(4)
    mirror = ForwardMirror(BAND, DT, "supervised")
    coder, slave, energy = CoderState(), ReconState(), 0.0
    u = 0.0
    for tick in range(400):
        u += rng.uniform(-0.08, 0.1)
        energy += 0.5 * u * u * DT
        send, coder = code(coder, u, BAND)
        sample = (u, energy) if send else None
        mirror.offered(tick, sample)
        slave_u, slave = reconstruct(slave, sample, DT, BAND, "supervised", True)
        assert mirror.u_s(tick) == slave_u
    assert slave.passive_ticks > 0  # the supervisor's passive hold was mirrored too
    assert mirror.u_s(400) is None  # a tick not decided yet is unknown


def test_it_forgets_what_no_prediction_needs_and_says_so():
    mirror = ForwardMirror(BAND, DT, "supervised")
    for tick in range(10):
        mirror.offered(tick, (1.0, 0.025 * (tick + 1)) if tick % 3 == 0 else None)
    assert mirror.u_s(8) == 1.0
    mirror.forget_before(6)
    assert mirror.u_s(5) is None and mirror.u_s(6) == 1.0 and mirror.u_s(-1) is None and mirror.u_s(None) is None
