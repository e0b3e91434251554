"""The heading predictor (operator.heading = "predicted"): a Smith predictor over the
plant phi_dot = omega (eq. 4-2).

The guidance reports the robot's heading tau late, and the command the PD sends
now acts tau later: with the measured heading the PD closes its loop through the
round trip, which at 20 Hz with Kp = 3, Kd = 0.2 is lightly damped at 200 ms one
way and unstable past ~270 ms. The predictor adds to the reported
heading the turn that the commands already sent will still make:

    phi_hat(k) = phi(j) + sum over master ticks i in (cmd_tick, k) of omega_i dt

where the guidance of slave tick j carries `cmd_tick`, the newest master tick whose
command its pose has integrated (slave.node). With the robot doing what it was
told, phi_hat is the heading at the moment the new command takes effect, and the
PD sees the delay-free loop of the thesis's 0 ms runs; what the robot did
otherwise (a turn-rate cap, the watchdog, the take-over) comes back with the
next guidance and is corrected, as in any Smith predictor (Smith 1957).

The commands are kept as runs of equal omega (the PD changes it once per
guidance), at most MAX_RUNS of them: a round trip of 2 s at 20 Hz is 40.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from dataclasses import dataclass

MAX_RUNS = 256  # runs of equal omega kept: beyond them the oldest turn is forgotten


@dataclass(frozen=True)
class TurnLog:
    """The commands sent, as (first master tick, omega in rad/s) runs, oldest first;
    each run lasts until the next one starts (the last one until now)."""

    runs: tuple[tuple[int, float], ...] = ()

    def sent(self, tick: int, omega_radps: float) -> TurnLog:
        """The log with master tick `tick`'s command (ticks come in order)."""
        if self.runs and self.runs[-1][1] == omega_radps:
            return self
        return TurnLog((*self.runs[-(MAX_RUNS - 1) :], (tick, omega_radps)))

    def _spans(self, cmd_tick: int, now_tick: int) -> Iterator[tuple[float, int]]:
        """(omega, ticks) of each run within the ticks (cmd_tick, now_tick), oldest first."""
        for i, (start, omega) in enumerate(self.runs):
            end = self.runs[i + 1][0] if i + 1 < len(self.runs) else now_tick
            ticks = min(end, now_tick) - max(start, cmd_tick + 1)
            if ticks > 0:
                yield omega, ticks

    def turn_after(self, cmd_tick: int, now_tick: int, dt_s: float) -> float:
        """The turn (rad) of the commands of ticks in (cmd_tick, now_tick): sent, not yet
        in the reported pose."""
        total = 0.0  # summed in order (not sum(): Python 3.12's compensated sum would change the bits)
        for omega, ticks in self._spans(cmd_tick, now_tick):
            total += omega * ticks * dt_s
        return total

    def pose_after(
        self, cmd_tick: int, now_tick: int, dt_s: float, pose: tuple[float, float, float], speed_mps: float
    ) -> tuple[float, float, float]:
        """The reported pose (x, y, phi) carried on by the commands of ticks in (cmd_tick,
        now_tick) at `speed_mps` (the wheel's, now: what the robot is being asked for):
        where the operator believes the robot is when its next command takes effect. Each
        run of equal omega is an arc of the unicycle x' = v cos phi, y' = v sin phi, phi' = omega."""
        x, y, phi = pose
        for omega, ticks in self._spans(cmd_tick, now_tick):
            t_s = ticks * dt_s
            if abs(omega) < 1e-9:
                x, y = x + speed_mps * t_s * math.cos(phi), y + speed_mps * t_s * math.sin(phi)
            else:
                turned = phi + omega * t_s
                x += speed_mps / omega * (math.sin(turned) - math.sin(phi))
                y -= speed_mps / omega * (math.cos(turned) - math.cos(phi))
                phi = turned
        return x, y, phi

    def forget_until(self, cmd_tick: int) -> TurnLog:
        """Drop the runs that ended at or before cmd_tick (in the pose already)."""
        runs = self.runs
        while len(runs) > 1 and runs[1][0] <= cmd_tick + 1:
            runs = runs[1:]
        return self if runs is self.runs else TurnLog(runs)
