"""Receiver-side reconstruction under the deadband (eq. 3-12 ... 3-18).

  * HLS (hold last sample): u_r = last received value;
  * modified HLS, eq. 3-15: u_r = sign(u*) max(0, |u*| - Delta) — the thesis
    writes u* - sign(u*) Delta, which flips the sign and *adds* energy when
    |u*| < Delta; the clamp keeps it the worst-case (least-energy) estimate;
  * supervised, eq. 3-13: HLS while the channel energy stays >= 0,
    modified HLS otherwise.

The supervisor needs the channel energy of eq. 3-18 at the receiver. Each
wave message carries the sender's cumulative input energy (sum of u^2/2 dt
up to that sample), so the receiver's estimate

    E_est = E_in(reported) + sum_{ticks since} lb^2/2 dt - E_out

is a lower bound of the true channel energy (lb = max(0, |u*| - Delta) is
the least an unsent sample can carry). HLS is used only when it keeps
E_est >= 0, which keeps the true energy >= 0 at every instant.

Crediting lb for a tick without a sample assumes the sample was withheld,
which holds on a link with a constant delay and no loss. Without a deadband
(every sample is sent), or with `credit_unsent=False` (a link that may lose
or delay samples unevenly: every distributed session), nothing is credited
and the passive value is bounded by the energy left,
sign(u*) min(|zeta_p|, sqrt(2 E_est / dt)): passive under loss and any
delay variation.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

from .deadband import Deadband, lower_bound


@dataclass(frozen=True)
class ReconState:
    last_value: float = 0.0  # u(t*), the most recent data arrived
    energy_in_j: float = 0.0  # sender's cumulative input energy, as reported
    energy_unsent_j: float = 0.0  # lower bound of the energy of samples not (yet) seen
    energy_out_j: float = 0.0  # what this side has output
    passive_ticks: int = 0  # ticks reconstructed by modified HLS

    @property
    def energy_estimate_j(self) -> float:
        return self.energy_in_j + self.energy_unsent_j - self.energy_out_j

    def credited(self, ticks: int, band: Deadband, dt_s: float) -> ReconState:
        """`ticks` more without a sample proven withheld (common/playout.py): the least
        energy each carried, lb^2/2 dt at the held value (eq. 3-13)."""
        lb = lower_bound(self.last_value, band)
        return replace(self, energy_unsent_j=self.energy_unsent_j + ticks * 0.5 * lb * lb * dt_s)


def modified_hls(last_value: float, band: Deadband) -> float:
    """eq. 3-15 (clamped): the least-energy value an unsent sample can have."""
    return math.copysign(lower_bound(last_value, band), last_value)


def reconstruct(
    state: ReconState,
    received: tuple[float, float] | None,
    dt_s: float,
    band: Deadband,
    strategy: str = "supervised",
    credit_unsent: bool = True,
    predicted: float | None = None,
) -> tuple[float, ReconState]:
    """One receiver tick, eq. 3-12: the value that arrived, else zeta(u(t*), t).

    `received` is (value, sender cumulative energy in J) or None. `predicted`: zeta's
    value for this tick when it is not the hold (deadband.predict "echo", common/echo.py;
    the sender's band judged against it, so the bounds below hold around it).
    """
    if received is not None:
        value, energy_in = received
        out_energy = state.energy_out_j + 0.5 * value * value * dt_s
        return value, ReconState(value, max(energy_in, state.energy_in_j), 0.0, out_energy, state.passive_ticks)
    last = state.last_value if predicted is None else predicted
    credit = credit_unsent and band.kind != "none"  # nothing is withheld without a deadband
    lb = lower_bound(last, band) if credit else 0.0
    unsent = state.energy_unsent_j + 0.5 * lb * lb * dt_s
    hls_out = state.energy_out_j + 0.5 * last * last * dt_s
    if strategy == "hls":
        use_hls = True
    elif strategy == "modified_hls":
        use_hls = False
    elif strategy == "supervised":  # eq. 3-13
        use_hls = state.energy_in_j + unsent - hls_out >= 0.0
    else:
        raise ValueError(f"unknown reconstruction strategy {strategy!r}")
    if use_hls:
        return last, ReconState(state.last_value, state.energy_in_j, unsent, hls_out, state.passive_ticks)
    if credit:
        value = modified_hls(last, band)
    else:
        budget = max(0.0, state.energy_in_j + unsent - state.energy_out_j)
        value = math.copysign(min(abs(modified_hls(last, band)), math.sqrt(2.0 * budget / dt_s)), last)
    out_energy = state.energy_out_j + 0.5 * value * value * dt_s
    return value, ReconState(state.last_value, state.energy_in_j, unsent, out_energy, state.passive_ticks + 1)


@dataclass(frozen=True)
class ChannelEnergy:
    """Passivity observer of one direction: E = sum (u_in^2 - u_out^2)/2 dt, eq. 3-18.

    u_in is what the sender's port produced every tick (sent or not), u_out
    what the receiver's port used. A passive channel keeps E >= 0.
    """

    energy_j: float = 0.0
    min_j: float = 0.0

    def step(self, u_in: float, u_out: float, dt_s: float) -> ChannelEnergy:
        e = self.energy_j + 0.5 * (u_in * u_in - u_out * u_out) * dt_s
        return ChannelEnergy(e, min(self.min_j, e))


@dataclass(frozen=True)
class ArrivalObserver:
    """Passivity observer of one direction at its receiver, streaming: at each sample's
    arrival E_obs = E_in(t - tau) - E_out(t), the sender's cumulative input energy that
    the sample reports minus what this receiver has output by now (eq. 3-18).

    E_in only grows, so E_obs is a lower bound of the channel energy at t (the
    time-domain passivity observer's form): E_obs >= 0 at every arrival means the
    energy the receiver used was there, including what its reconstruction took on
    credit for withheld samples. It needs no clock shared with the sender, and the
    same code observes a simulated and a distributed session.
    """

    last_j: float = 0.0
    min_j: float = 0.0
    arrivals: int = 0

    def arrival(self, energy_in_j: float, energy_out_j: float) -> ArrivalObserver:
        e = energy_in_j - energy_out_j
        return ArrivalObserver(e, min(self.min_j, e), self.arrivals + 1)
