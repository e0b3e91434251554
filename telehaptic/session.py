"""Session options (docs/contract.md "Session options") and the config keys they set.

The configuration is the one source of truth. Each dedicated option is a
shorthand for config keys, applied after --config and --set (the rule the
docs/configuration.md states): an option left unset (None) leaves the config's value.

    --delay-ms    link.delay_ms          --noise       sonar.noise_std_m
    --jitter-ms   link.jitter_ms         --rate-hz     session.rate_hz
    --loss        link.loss              --time-limit  session.time_limit_s
    --deadband    deadband.kind and deadband.delta (constant) or .epsilon (relative)

map, algorithm and seed name the run rather than configure it, so they are
options only.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from telehaptic.common.config import Config
from telehaptic.common.config_dict import config_from_dict, config_to_dict
from telehaptic.common.deadband import Deadband, configured_band, parse_deadband
from telehaptic.common.errors import ConfigError
from telehaptic.common.maps import MapSpec
from telehaptic.configfile import DEFAULT_PROFILE, DISTRIBUTED_LAYER, config_hash, load_config
from telehaptic.maps_io import load_map

OPERATORS = ("autopilot", "keyboard", "gamepad", "replay")
# option field -> (section, key, command-line spelling)
OPTION_KEYS = {
    "delay_ms": ("link", "delay_ms", "--delay-ms"),
    "jitter_ms": ("link", "jitter_ms", "--jitter-ms"),
    "loss": ("link", "loss", "--loss"),
    "noise_m": ("sonar", "noise_std_m", "--noise"),
    "rate_hz": ("session", "rate_hz", "--rate-hz"),
    "time_limit_s": ("session", "time_limit_s", "--time-limit"),
}


@dataclass(frozen=True)
class SessionOptions:
    map: str = "map1"
    algorithm: str = "prf"
    seed: int = 0
    delay_ms: float | None = None
    jitter_ms: float | None = None
    loss: float | None = None
    deadband: str | None = None
    noise_m: float | None = None
    rate_hz: float | None = None
    time_limit_s: float | None = None
    operator: str | None = None  # operator.kind: who drives (--operator)
    profile: str = DEFAULT_PROFILE  # the named profile under the config (--profile; telehaptic.configfile)

    def __post_init__(self) -> None:
        if self.algorithm not in ("prf", "vfh"):
            raise ConfigError(f"--algorithm {self.algorithm}: must be prf or vfh")
        if self.seed < 0:
            raise ConfigError(f"--seed {self.seed}: must be >= 0")
        for name in OPTION_KEYS:
            v = getattr(self, name)
            if v is not None and (isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v)):
                raise ConfigError(f"{OPTION_KEYS[name][2]} {v}: must be a number")
        if self.operator is not None and self.operator not in OPERATORS:
            raise ConfigError(f"--operator {self.operator}: must be one of {', '.join(OPERATORS)}")
        if self.deadband is not None:
            try:
                parse_deadband(self.deadband)
            except ValueError as exc:
                raise ConfigError(str(exc)) from None

    def layers(self) -> list[tuple[str, dict[str, dict[str, Any]]]]:
        """The options given, as config layers (source, {section: {key: value}})."""
        out: list[tuple[str, dict[str, dict[str, Any]]]] = []
        for name, (section, key, flag) in OPTION_KEYS.items():
            value = getattr(self, name)
            if value is not None:
                out.append((f"{flag} {value:g}", {section: {key: float(value)}}))
        if self.deadband is not None:
            band = parse_deadband(self.deadband)
            body: dict[str, Any] = {"kind": band.kind}
            if band.kind == "constant":
                body["delta"] = band.delta
            elif band.kind == "relative":
                body["epsilon"] = band.epsilon
            out.append((f"--deadband {self.deadband}", {"deadband": body}))
        if self.operator is not None:
            out.append((f"--operator {self.operator}", {"operator": {"kind": self.operator}}))
        return out


def band_of(cfg: Config) -> Deadband:
    """The feedback's deadband as the config sets it, whatever it codes (the summary's
    `deadband`; `deadband_signal` says whether it judges the wave or the force)."""
    return configured_band(cfg.deadband)


def apply_options(cfg: Config, opts: SessionOptions) -> Config:
    """The config with the options that were given on top (the Python API's form of
    the command line's layering; the options win, unset ones change nothing)."""
    layers = opts.layers()
    if not layers:
        return cfg
    data = config_to_dict(cfg)
    origins: dict[str, str] = {}
    for source, layer in layers:
        for section, body in layer.items():
            data[section].update(body)
            origins.update({f"{section}.{k}": source for k in body})
    return config_from_dict(data, "<options>", origins)


def summary_fields(cfg: Config, opts: SessionOptions, map_name: str) -> dict[str, Any]:
    """The summary's first keys (docs/contract.md), read from the effective config."""
    return {
        "map": map_name,
        "algorithm": opts.algorithm,
        "seed": opts.seed,
        "profile": opts.profile,
        "config_hash": config_hash(cfg),
        "delay_ms": cfg.link.delay_ms,
        "jitter_ms": cfg.link.jitter_ms,
        "loss": cfg.link.loss,
        "deadband": band_of(cfg).label(),
        "deadband_directions": cfg.deadband.directions,
        "deadband_signal": cfg.deadband.signal,
        "operator": cfg.operator.kind,
        "noise_m": cfg.sonar.noise_std_m,
        "rate_hz": cfg.session.rate_hz,
    }


def session_record(
    cfg: Config, opts: SessionOptions, transport: str, security: str, link_protocol: str
) -> dict[str, Any]:
    """A session as a role's report keeps it: its options and whole configuration, so that
    `telehaptic report` names the session as it ran (session_of_record reads it back); the
    transport as configured, how the link was secured (paired, certs, insecure) and the
    protocol the roles spoke (tls, quic, tcp, udp)."""
    return {
        "map": opts.map,
        "algorithm": opts.algorithm,
        "seed": opts.seed,
        "profile": opts.profile,
        "transport": transport,
        "security": security,
        "link_protocol": link_protocol,
        "config": config_to_dict(cfg),
    }


def session_of_record(record: Any, source: str) -> tuple[Config, SessionOptions, str]:
    """(config, options, transport) of a report's session record; ConfigError when malformed."""
    if not isinstance(record, dict) or not isinstance(record.get("config"), dict):
        raise ConfigError(f"{source}: no session record (a report of an older telehaptic): run the roles again")
    fields = {"map": str, "algorithm": str, "seed": int, "profile": str, "transport": str}
    for key, kind in fields.items():
        value = record.get(key)
        if isinstance(value, bool) or not isinstance(value, kind):
            raise ConfigError(f"{source}: a malformed session record ({key} = {value!r})")
    cfg = config_from_dict(record["config"], f"{source}: its session's configuration", {})
    opts = SessionOptions(
        map=record["map"], algorithm=record["algorithm"], seed=record["seed"], profile=record["profile"]
    )
    return cfg, opts, record["transport"]


@dataclass(frozen=True)
class ConfigSources:
    """What a command layers over the defaults and its profile: each --config file, then
    each --set KEY=VALUE."""

    files: tuple[str, ...] = ()
    sets: tuple[str, ...] = ()


def load_session(
    request: SessionOptions, sources: ConfigSources, distributed: bool
) -> tuple[Config, SessionOptions, MapSpec]:
    """(config, options, map) of a session command: the options given are layered over
    --config and --set (docs/contract.md), `run`/`slave`/`master` start from 200 ms. The
    options returned name the run (map, algorithm, seed, profile): the rest are in the config."""
    base = DISTRIBUTED_LAYER if distributed else None
    cfg = load_config(sources.files, sources.sets, request.layers(), base, request.profile)
    opts = SessionOptions(map=request.map, algorithm=request.algorithm, seed=request.seed, profile=request.profile)
    return cfg, opts, load_map(request.map, cfg.robot.body_radius_m)
