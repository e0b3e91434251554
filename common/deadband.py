"""Perceptual deadband coders (section 3-2-2) and the isotropic deadzone (section B-1-1).

A coder is a pure step: (state, sample) -> (send?, new state). Its state
counts the values offered (`samples`) and the values transmitted (`sent`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .config import DeadbandConfig


@dataclass(frozen=True)
class Deadband:
    """kind "none", "constant" (width delta) or "relative" (epsilon, floor delta_min)."""

    kind: str = "none"
    delta: float = 0.0
    epsilon: float = 0.0
    delta_min: float = 0.0

    def __post_init__(self) -> None:
        if self.kind not in ("none", "constant", "relative"):
            raise ValueError(f"deadband kind must be none, constant or relative, not {self.kind!r}")
        for name in ("delta", "epsilon", "delta_min"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0.0):
                raise ValueError(f"deadband {name} must be a finite number >= 0, not {value!r}")

    def width(self, last_sent: float) -> float:
        """Delta around the last value sent."""
        if self.kind == "constant":
            return self.delta
        if self.kind == "relative":
            return max(self.epsilon * abs(last_sent), self.delta_min)  # eq. 3-11 with Delta >= Delta_min
        return 0.0

    def label(self) -> str:
        if self.kind == "constant":
            return f"constant:{self.delta:g}"
        if self.kind == "relative":
            return f"relative:{self.epsilon:g}"
        return "none"


def parse_deadband(text: str, delta_min: float = 0.0) -> Deadband:
    """`none`, `constant:D` or `relative:E` (docs/contract.md --deadband)."""
    kind, _, value = text.partition(":")
    if kind == "none" and not value:
        return Deadband()
    if kind in ("constant", "relative") and value:
        try:
            number = float(value)
        except ValueError:
            number = float("nan")
        if math.isfinite(number) and number >= 0.0:
            if kind == "constant":
                return Deadband("constant", delta=number, delta_min=delta_min)
            return Deadband("relative", epsilon=number, delta_min=delta_min)
    raise ValueError(f"--deadband {text!r}: expected none, constant:D or relative:E with a number >= 0")


def configured_band(config: DeadbandConfig) -> Deadband:
    """The band of the configuration, whatever it codes."""
    if config.kind == "constant":
        return Deadband("constant", delta=config.delta, delta_min=config.delta_min)
    if config.kind == "relative":
        return Deadband("relative", epsilon=config.epsilon, delta_min=config.delta_min)
    return Deadband()


def band_for(config: DeadbandConfig, stream: str) -> Deadband:
    """The band that codes wave stream `stream` ("m2s_wave" or "s2m_wave"): the configured
    one, except on the forward stream when only the feedback is coded (section 4-2-1),
    and on the backward stream when the band judges the force F_s, not the wave."""
    if stream == "m2s_wave" and config.directions == "feedback":
        return Deadband()
    if stream == "s2m_wave" and config.signal != "wave":
        return Deadband()
    return configured_band(config)


def force_band(config: DeadbandConfig) -> Deadband | None:
    """The band on the feedback force F_s (section 4-2-1: "the deadband approach is
    applied to the feedback force F_s"), or None when the band codes the wave v_s.

    signal "force": the slave's port holds F_s at the last value that left the band,
    so the force the wave carries and the operator feels is F_s low-passed (Fig. 5-2);
    the wave itself is sent every tick. signal "force_gate": the band on F_s decides
    when the backward wave v_s is sent, and the master holds the wave in between
    (the reading of section 4-1-8: "if no value is sent, the returning wave
    v_m(t - tau) = v_m(t_k - tau)")."""
    if config.signal == "wave" or config.kind == "none":
        return None
    return configured_band(config)


def must_send(value: float, last_sent: float | None, band: Deadband) -> bool:
    """Omega(t) of section 3-2-2: transmit when the value leaves the band
    around the last value sent, or when its sign flips (eq. 3-10)."""
    if last_sent is None or band.kind == "none":
        return True
    if abs(value - last_sent) >= band.width(last_sent):
        return True
    return value * last_sent < 0.0  # eq. 3-10


def lower_bound(last_sent: float, band: Deadband) -> float:
    """The least |u| an untransmitted sample can have: max(0, |u_last| - Delta)."""
    return max(0.0, abs(last_sent) - band.width(last_sent))


@dataclass(frozen=True)
class CoderState:
    last_sent: float | None = None
    samples: int = 0
    sent: int = 0
    since_sent: int = 0  # samples offered since the last one transmitted


def code(
    state: CoderState,
    value: float,
    band: Deadband,
    refresh_after: int = 0,
    riding: bool = False,
    reference: float | None = None,
) -> tuple[bool, CoderState]:
    """Offer one sample; returns whether it is transmitted.

    `reference`: what the receiver will make of this tick if nothing is sent (its
    prediction, common/echo.py); the band and the sign rule judge the value against
    it. Default: the last value sent (the zero-order hold of eq. 3-12).

    `riding`: a frame leaves this tick anyway, so the sample goes in it (it costs
    bytes there, not a packet) and becomes the band's new reference. For the
    streams the thesis does not code (the command and the guidance); the waves' counts
    stay the thesis's.

    `refresh_after` > 0 also transmits a sample that many samples after the last
    one even inside the deadband. Not in the thesis: on a real link a receiver
    that lost samples (an outage, loss) may have spent the energy credit of the
    last one it got, and holds 0 until a new sample brings the sender's
    cumulative energy; a sender that stays inside its deadband would never
    bring it (found with a 10 s outage: the robot never moved again).
    """
    held = state.last_sent if reference is None or state.last_sent is None else reference
    send = riding or must_send(value, held, band) or (0 < refresh_after <= state.since_sent + 1)
    return send, CoderState(
        value if send else state.last_sent,
        state.samples + 1,
        state.sent + int(send),
        0 if send else state.since_sent + 1,
    )


# --- isotropic multi-DoF deadzone, section B-1-1 ----------------------------------


def deadzone_max_angle(p: float) -> float:
    """alpha_max = arcsin p, eq. B-3: the largest direction change left unsent."""
    return math.asin(min(max(p, 0.0), 1.0))


def deadzone_tangent_magnitude(p: float, magnitude: float) -> float:
    """|v_c at alpha_max| = cos(arcsin p) |v_i|, eq. B-4."""
    return math.cos(deadzone_max_angle(p)) * magnitude


@dataclass(frozen=True)
class VectorCoderState:
    last_sent: tuple[float, ...] | None = None
    samples: int = 0  # values offered (DoF x samples)
    sent: int = 0  # values transmitted


def code_vector(
    state: VectorCoderState, vec: np.ndarray, p: float, floor: float = 0.0
) -> tuple[bool, VectorCoderState]:
    """Transmit v_c when |v_i - v_c| > p |v_i| (eq. B-1); `floor` keeps a
    minimum radius around v_i = 0, as Delta_min does for the 1-DoF coder."""
    vec = np.asarray(vec, dtype=float).reshape(-1)
    if state.last_sent is None:
        send = True
    else:
        last = np.asarray(state.last_sent)
        d = float(np.linalg.norm(last - vec))  # eq. B-1
        send = d > max(p * float(np.linalg.norm(last)), floor)
    n = vec.size
    return send, VectorCoderState(
        tuple(vec.tolist()) if send else state.last_sent, state.samples + n, state.sent + (n if send else 0)
    )
