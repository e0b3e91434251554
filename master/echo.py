"""The slave's forward wave as the master works it out (deadband.predict "echo", common/echo.py).

The slave's u_s is its reconstruction (eq. 3-12 ... 3-15) of the samples the
master sent, one step per slave tick; on an exact link the slave's tick with
forward stream at master tick r has received exactly the samples sent at ticks
<= r. So the master runs the same `reconstruct` on its own samples, tick r after
tick r, and reads u_s(r) off it. On a link that loses or delays frames unevenly
this is a guess (the master then credits nothing, master/node.py).
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field

from telehaptic.common.deadband import Deadband
from telehaptic.common.reconstruction import ReconState, reconstruct

KEEP_TICKS = 4096  # forward ticks kept; a reference older than this is unknown (the sample is held)


@dataclass
class ForwardMirror:
    band: Deadband  # the band the master codes u_m with
    dt_s: float
    strategy: str
    sent: dict[int, tuple[float, float]] = field(default_factory=dict)  # tick -> (u_m, energy_j)
    state: ReconState = ReconState()
    outputs: deque[tuple[int, float]] = field(default_factory=deque)  # (ref tick, u_s)
    next_tick: int = 0  # the next forward tick to reconstruct
    offered_tick: int = -1  # the newest master tick whose sample (or none) is decided

    def offered(self, tick: int, sample: tuple[float, float] | None) -> None:
        """The master's tick `tick` sent `sample` (u_m, cumulative energy) or nothing."""
        self.offered_tick = tick
        if sample is not None:
            self.sent[tick] = sample
            if len(self.sent) > KEEP_TICKS:  # nothing refers so far back: reconstruct up to it
                self._advance(next(iter(self.sent)))

    def u_s(self, ref_tick: int | None) -> float | None:
        """u_s on the slave at forward tick `ref_tick` (None: unknown, or not yet decided)."""
        if ref_tick is None or ref_tick < 0 or ref_tick > self.offered_tick:
            return None
        self._advance(ref_tick)
        if not self.outputs or ref_tick < self.outputs[0][0]:
            return None
        return self.outputs[ref_tick - self.outputs[0][0]][1]

    def _advance(self, to_tick: int) -> None:
        while self.next_tick <= to_tick:
            received = self.sent.pop(self.next_tick, None)
            # every tick without a sample credited as withheld: as on the slave on an exact link, or
            # once its playout has proven it (common/playout.py)
            value, self.state = reconstruct(self.state, received, self.dt_s, self.band, self.strategy, True)
            self.outputs.append((self.next_tick, value))
            if len(self.outputs) > KEEP_TICKS:
                self.outputs.popleft()
            self.next_tick += 1

    def forget_before(self, ref_tick: int) -> None:
        """No prediction will look before `ref_tick` again (references only grow)."""
        while self.outputs and self.outputs[0][0] < ref_tick:
            self.outputs.popleft()
