"""deadband.predict "echo": the backward wave predicted from the master's own forward wave.

Eq. 3-7 at the slave's port gives v_s = u_s - sqrt(2/b) F_s while no cap holds the
speed: with no force the backward wave is the forward wave coming back. Under
the zero-order hold of eq. 3-12 every change of u_s is a change of v_s, so the
band sends the operator's own acceleration back to him (a map 2 PRF run: 15 of
51 samples before the first sphere, and most of the rest re-accelerating after
each stop). Here the reconstruction function zeta of eq. 3-12 predicts instead

    v_hat(t) = u_s(t) - d,    d = u_s(t_k) - v_s(t_k)

with t_k the last sample sent: the prediction carries on what the force took
from the echo at that sample, and the echo itself costs nothing. The slave
knows its u_s; the master works the same u_s out by running the slave's
reconstruction of the forward wave on the samples it sent (master/echo.py). To
line the two up, each backward sample says how far the slave's forward stream
had got (`ref_tick`: the master tick its forward playout plays, or on an exact link
the newest master frame heard plus the ticks since): tick t_k + i on the slave is
ref_tick + i on the master.

While a cap holds the speed (unsafe's stop, the rear guard, the robot's limits)
v_s is no echo of u_s; the slave then sends no ref_tick and both sides hold the
sample, as in the thesis.

The slave's band judges v_s against v_hat (common.deadband.code's `reference`), so
an unsent v_s lies within the band around v_hat, and the receiver's credit of
eq. 3-13 is the least |v| in that band, as for the hold. On an exact link the two
v_hat are equal to the bit; on a link that loses or delays frames unevenly they
may differ, and the master credits nothing (the energy left bounds what it
outputs, common/reconstruction.py).
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Residual:
    """The last backward sample, as the prediction of the ticks after it uses it."""

    ref_tick: int | None  # the slave's forward stream at the sample; None: hold the sample
    value: float  # v_s(t_k)
    offset: float  # d = u_s(t_k) - v_s(t_k)

    def predict(self, u_s: float | None) -> float:
        """v_hat at a later tick where the slave's forward wave is `u_s` (eq. 3-12's zeta)."""
        if self.ref_tick is None or u_s is None:
            return self.value
        return u_s - self.offset


def residual(ref_tick: int | None, u_s: float | None, v_s: float) -> Residual:
    """The sample v_s sent with the forward wave at u_s (None: unknown, the sample is held)."""
    if ref_tick is None or u_s is None:
        return Residual(None, v_s, 0.0)
    return Residual(ref_tick, v_s, u_s - v_s)
