"""Configuration as frozen dataclasses, validated from plain dicts.

`config_from_dict` is pure: file reading and layering live in
`telehaptic.configfile`. The values themselves, each with the thesis section
it comes from, are in `config/defaults.toml`; the dataclasses below carry no
defaults so that there is exactly one place where a value is written.

Every field declares what it accepts (`_num`, `_int`, `_choice`, `_vec`); an
unknown key, a missing key, a wrong type or a value out of range raises
`ConfigError` naming the file, the key and what is allowed.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field
from typing import Any

from .errors import ConfigError

# --- field declarations --------------------------------------------------


def _num(lo: float | None = None, hi: float | None = None, *, lo_open: bool = False) -> Any:
    return field(metadata={"kind": "num", "lo": lo, "hi": hi, "lo_open": lo_open})


def _int(lo: int | None = None, hi: int | None = None) -> Any:
    return field(metadata={"kind": "int", "lo": lo, "hi": hi})


def _choice(*choices: str) -> Any:
    return field(metadata={"kind": "choice", "choices": choices})


def _text() -> Any:
    return field(metadata={"kind": "text"})


def _bool() -> Any:
    return field(metadata={"kind": "bool"})


def _path() -> Any:
    return field(metadata={"kind": "path"})  # a file's path, "" for none


def _texts() -> Any:
    return field(metadata={"kind": "texts"})


def _vec(length: int, lo: float | None = None, hi: float | None = None) -> Any:
    return field(metadata={"kind": "vec", "length": length, "lo": lo, "hi": hi})


def _windows() -> Any:
    return field(metadata={"kind": "windows"})  # [[start_s, end_s], ...] with 0 <= start < end


# --- sections --------------------------------------------------------------


@dataclass(frozen=True)
class RobotConfig:
    """Pioneer P3-DX, Tables 4-1 and 4-2."""

    wheel_radius_m: float = _num(0.0, lo_open=True)
    axle_length_m: float = _num(0.0, lo_open=True)
    max_speed_mps: float = _num(0.0, lo_open=True)
    max_turn_rate_dps: float = _num(0.0, lo_open=True)
    swing_radius_m: float = _num(0.0, lo_open=True)
    body_radius_m: float = _num(0.0, lo_open=True)

    @property
    def max_turn_rate_radps(self) -> float:
        return math.radians(self.max_turn_rate_dps)

    @property
    def max_wheel_speed_radps(self) -> float:
        # The speed limit of Table 4-1 is the rim speed of one wheel.
        return self.max_speed_mps / self.wheel_radius_m


@dataclass(frozen=True)
class SonarConfig:
    """The 16-sonar ring (poses in docs/design.md) and its range model."""

    max_range_m: float = _num(0.0, lo_open=True)
    beam_width_deg: float = _num(0.0, 90.0)
    rays_per_beam: int = _int(1, 64)
    noise_std_m: float = _num(0.0)
    median_window: int = _int(1, 15)


@dataclass(frozen=True)
class PrfConfig:
    """Parametric risk field, Table 3-1 and section 2-3-1."""

    r_pz_m: float = _num(0.0, lo_open=True)
    a_max: float = _num(0.0, lo_open=True)  # m/s^2; key named as in docs/contract.md
    d_min_m: float = _num(0.0, lo_open=True)
    t_ahead_s: float = _num(0.0)
    shape: str = _choice("linear", "cosine", "shifted_cosine")
    aggregation: str = _choice("max_min", "sum", "mean")
    psi: float = _num(0.0, lo_open=True)


@dataclass(frozen=True)
class VfhConfig:
    """VFH+, sections 2-3-2, 3-1-2 and 4-1-6."""

    cell_size_m: float = _num(0.01, 1.0)
    window_m: float = _num(0.0, lo_open=True)
    certainty_increment: int = _int(1, 255)
    certainty_decrement: int = _int(0, 255)
    certainty_max: int = _int(1, 255)
    sector_deg: float = _num(0.5, 90.0)
    magnitude_b_per_m2: float = _num(0.0, lo_open=True)
    histogram: str = _choice("max", "sum")
    tau_high: float = _num(0.0, lo_open=True)
    tau_low: float = _num(0.0)
    mask_certainty_min: int = _int(0, 255)
    min_turning_radius_m: float = _num(0.0)
    s_max_sectors: int = _int(1, 360)
    safety_distance_m: float = _num(0.0)
    mu: tuple[float, float, float] = _vec(3, 0.0)
    force_half_width_deg: float = _num(0.0, 180.0)
    psi: float = _num(0.0, lo_open=True)
    force_lowpass_s: float = _num(0.0, 10.0)

    @property
    def n_sectors(self) -> int:
        return int(round(360.0 / self.sector_deg))

    @property
    def window_cells(self) -> int:
        return int(round(self.window_m / self.cell_size_m))

    @property
    def d_max_m(self) -> float:
        # eq. 2-17: (w_s - 1)/2 cells, from the centre cell to the window's edge cell.
        return (self.window_cells - 1) / 2.0 * self.cell_size_m

    @property
    def magnitude_a(self) -> float:
        # eq. 2-17: a - b*d_max^2 = 1.
        return 1.0 + self.magnitude_b_per_m2 * self.d_max_m**2


@dataclass(frozen=True)
class AutomatonConfig:
    """Shared-control automaton, Fig. 3-1, section 3-1-1 and 4-1-6."""

    d_obs_m: float = _num(0.0, lo_open=True)
    d_min_m: float = _num(0.0, lo_open=True)
    unsafe_release_m: float = _num(0.0, lo_open=True)
    alpha: float = _num(0.0, 1.0)
    gains_k: tuple[float, ...] = _vec(8, 0.0)
    d_near_goal_m: float = _num(0.0)
    iota: float = _num(0.0, 1.0)
    v_max_mps: float = _num(0.0, lo_open=True)
    unsafe_turn_dps: float = _num(0.0, lo_open=True)
    unsafe: str = _choice("spin", "thesis")


@dataclass(frozen=True)
class OperatorConfig:
    """PD autopilot, eq. 4-2 and 4-3, and the heading estimate it acts on."""

    kp: float = _num(0.0)
    kd: float = _num(0.0)
    # phi_hat_R of eq. 4-2, "an estimation of the current robot's orientation" (section 4-1-4):
    # "measured" the heading as the delayed guidance reports it (the thesis's runs); "predicted"
    # that heading plus the turn the commands already sent will make (master/predictor.py);
    # "local" the robot's own: the PD runs on the robot, on the operator's heading intent
    heading: str = _choice("measured", "predicted", "local")
    # who drives: the PD autopilot, or a person at the keys or a gamepad
    kind: str = _choice("autopilot", "keyboard", "gamepad", "replay")
    deadman_s: float = _num(0.1, 5.0)  # no key (stick at rest) this long: the hand lets go
    person_offset_deg: float = _num(0.0, 180.0)  # "local": how far a full turn leans the course


@dataclass(frozen=True)
class WheelConfig:
    """The simulated 1-DoF steering wheel of section 4-1-8 (Fig. 4-7)."""

    mass_kg: float = _num(0.0, lo_open=True)
    hand_gain_nspm: float = _num(0.0)


@dataclass(frozen=True)
class WaveConfig:
    """Wave transformation, section 3-2-1 and 4-1-7."""

    b: float = _num(0.0, lo_open=True)


@dataclass(frozen=True)
class DeadbandConfig:
    """Deadband coders, section 3-2-2, 4-2-1 and Table 3-2."""

    kind: str = _choice("none", "constant", "relative")
    directions: str = _choice("both", "feedback")
    signal: str = _choice("wave", "force", "force_gate")
    predict: str = _choice("hold", "echo")
    omega_radps: float = _num(0.0)
    guide_heading_deg: float = _num(0.0, 180.0)
    guide_force_n: float = _num(0.0)
    delta: float = _num(0.0)
    epsilon: float = _num(0.0)
    delta_min: float = _num(0.0)


@dataclass(frozen=True)
class ReconstructionConfig:
    """Receiver-side reconstruction, eq. 3-12 ... 3-18."""

    strategy: str = _choice("supervised", "hls", "modified_hls")


@dataclass(frozen=True)
class SessionConfig:
    """Timing and per-run randomisation of a session."""

    rate_hz: float = _num(1.0, 10_000.0)  # below 1 Hz no watchdog or heartbeat bound holds
    perception_divider: int = _int(1, 1000)
    time_limit_s: float = _num(0.0, 86_400.0, lo_open=True)  # a day at most
    start_jitter_m: float = _num(0.0)
    start_jitter_deg: float = _num(0.0)
    cmd_rate_hz: float = _num(5.0)

    def cmd_divider(self) -> int:
        """Send omega_m every N wave ticks: N = floor(rate / cmd_rate), so the command
        stream (also the keep-alive) never runs slower than cmd_rate_hz."""
        return max(1, int(self.rate_hz // self.cmd_rate_hz))


@dataclass(frozen=True)
class LinkConfig:
    """The network between the two sides, each direction alike: the delay line of a
    simulated session, the relay of `telehaptic run` (its start values)."""

    delay_ms: float = _num(0.0, 60_000.0)  # the relay's control port takes the same ranges
    jitter_ms: float = _num(0.0, 10_000.0)
    loss: float = _num(0.0, 1.0)
    rate_bps: float = _num(0.0, 1e10)
    outages_s: tuple[tuple[float, float], ...] = _windows()
    reorder: bool = _bool()  # simulated sessions: jitter reorders the frames, as the relay's UDP
    exact: str = _choice("never", "ideal")  # when the nodes may take a simulated link as exact (common.ports.Link)

    @property
    def delay_s(self) -> float:
        return self.delay_ms / 1000.0


@dataclass(frozen=True)
class TransportConfig:
    """Zenoh and the distributed roles; --listen/--connect/--session on the command line win."""

    mode: str = _choice("peer", "client")
    listen: tuple[str, ...] = _texts()
    connect: tuple[str, ...] = _texts()
    session: str = _text()
    lease_ms: int = _int(100, 600_000)
    keep_alive: int = _int(1, 100)
    watchdog_s: float = _num(0.0, lo_open=True)
    watchdog_ramp_s: float = _num(0.0)
    peer_timeout_s: float = _num(0.0, lo_open=True)
    wave_refresh_s: float = _num(0.0)
    wave_refresh_links: str = _choice("lossy", "all")
    heartbeat_s: float = _num(0.0, lo_open=True)
    future_tolerance_s: float = _num(0.0, lo_open=True)
    max_age_s: float = _num(0.0, 3600.0)
    clock_refresh_s: float = _num(0.0, 3600.0, lo_open=True)
    playout_s: float = _num(0.0, 10.0)

    def refresh_ticks(self, rate_hz: float, exact_link: bool) -> int:
        """Ticks between wave refreshes on this link (0: none)."""
        if exact_link and self.wave_refresh_links == "lossy":
            return 0
        return int(round(self.wave_refresh_s * rate_hz))


SESSION_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9_.-]{0,63}")


def check_session_name(name: str, what: str) -> None:
    """A session id is one key-expression chunk (telehaptic/<session>/...): letters, digits,
    '_', '.', '-', 1 to 64 of them, starting with a letter or digit. Anything else could be
    a wildcard ('*', '**', '$*') reaching another session's keys, or an empty or nested chunk."""
    if not SESSION_NAME.fullmatch(name):
        raise ConfigError(
            f"{what} {name!r}: a session is 1 to 64 letters, digits, '_', '.' or '-', starting with a letter "
            "or digit (no wildcards, no '/')"
        )


@dataclass(frozen=True)
class SecurityConfig:
    """Zenoh TLS, user/password and access control (telehaptic/link/transport.py; docs/reliability.md)."""

    tls: bool = _bool()
    ca_cert: str = _path()
    slave_cert: str = _path()
    slave_key: str = _path()
    master_cert: str = _path()
    master_key: str = _path()
    auth: bool = _bool()
    users_file: str = _path()
    acl: bool = _bool()


@dataclass(frozen=True)
class Config:
    """The whole configuration; one attribute per TOML section."""

    robot: RobotConfig
    sonar: SonarConfig
    prf: PrfConfig
    vfh: VfhConfig
    automaton: AutomatonConfig
    operator: OperatorConfig
    wheel: WheelConfig
    wave: WaveConfig
    deadband: DeadbandConfig
    reconstruction: ReconstructionConfig
    session: SessionConfig
    link: LinkConfig
    transport: TransportConfig
    security: SecurityConfig

    def max_age_s(self) -> float:
        """The oldest a frame may arrive (transport.max_age_s; 0: the link's delay, five
        times its jitter and the watchdog's latch, so that a session on its configured link
        never meets it)."""
        t = self.transport
        if t.max_age_s > 0.0:
            return t.max_age_s
        return self.link.delay_s + 5.0 * self.link.jitter_ms / 1000.0 + t.watchdog_s

    def __post_init__(self) -> None:
        t = self.transport
        check_session_name(t.session, "transport.session")
        coded = self.deadband.omega_radps > 0.0 or self.deadband.guide_heading_deg > 0.0
        if coded and t.heartbeat_s >= t.watchdog_s:
            raise ConfigError(
                f"transport.heartbeat_s = {t.heartbeat_s}: must be below transport.watchdog_s = {t.watchdog_s} "
                "when deadband.omega_radps or guide_heading_deg codes a stream (the watchdog would stop the "
                "robot between heartbeats)"
            )
        if self.deadband.predict == "echo" and self.deadband.signal != "wave":
            raise ConfigError(
                f"deadband.predict = echo: predicts the backward wave, so needs deadband.signal = wave, "
                f"not {self.deadband.signal}"
            )
        if self.deadband.predict == "echo" and coded:
            # the master's mirror of the slave's u_s credits a withheld forward tick at once; the
            # slave's playout credits it when a later frame proves it, which with coded streams
            # comes up to a heartbeat later: the two predictions then part (tests/integration/test_echo.py)
            raise ConfigError(
                "deadband.predict = echo: must have a frame every tick (deadband.omega_radps = 0 and "
                "deadband.guide_heading_deg = 0, e.g. --profile dense)"
            )
        if 0.0 < self.link.rate_bps < 1000.0:
            raise ConfigError(f"link.rate_bps = {self.link.rate_bps}: must be 0 (no cap) or at least 1000 b/s")
        if self.vfh.tau_low > self.vfh.tau_high:
            raise ConfigError(f"vfh.tau_low = {self.vfh.tau_low}: must not exceed vfh.tau_high = {self.vfh.tau_high}")
        if self.automaton.unsafe_release_m < self.automaton.d_min_m:
            raise ConfigError(
                f"automaton.unsafe_release_m = {self.automaton.unsafe_release_m}: "
                f"must be >= automaton.d_min_m = {self.automaton.d_min_m}"
            )
        if self.automaton.d_obs_m >= self.sonar.max_range_m:
            raise ConfigError(
                f"automaton.d_obs_m = {self.automaton.d_obs_m}: must be below "
                f"sonar.max_range_m = {self.sonar.max_range_m} (section 3-1-1)"
            )
        n = 360.0 / self.vfh.sector_deg
        if abs(n - round(n)) > 1e-9:
            raise ConfigError(f"vfh.sector_deg = {self.vfh.sector_deg}: 360 must be a multiple of it")
