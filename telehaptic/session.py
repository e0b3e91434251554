"""Session options (CONTRACT.md "Session options") and what they set in the config."""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

from telehaptic.common.config import Config
from telehaptic.common.deadband import Deadband, parse_deadband
from telehaptic.common.errors import ConfigError


@dataclass(frozen=True)
class SessionOptions:
    map: str = "map1"
    algorithm: str = "prf"
    delay_ms: float = 0.0
    jitter_ms: float = 0.0
    loss: float = 0.0
    deadband: str = "none"
    noise_m: float = 0.0
    rate_hz: float = 20.0
    seed: int = 0
    time_limit_s: float = 120.0

    def __post_init__(self) -> None:
        if self.algorithm not in ("prf", "vfh"):
            raise ConfigError(f"--algorithm {self.algorithm}: must be prf or vfh")
        for name, lo in (("delay_ms", 0.0), ("jitter_ms", 0.0), ("noise_m", 0.0)):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= lo):
                raise ConfigError(f"--{name.replace('_', '-')} {v}: must be a number >= {lo:g}")
        if not (0.0 <= self.loss <= 1.0):
            raise ConfigError(f"--loss {self.loss}: must be a probability in [0, 1]")
        if not (math.isfinite(self.rate_hz) and 0.0 < self.rate_hz <= 10_000.0):
            raise ConfigError(f"--rate-hz {self.rate_hz}: must be in (0, 10000]")
        if not (math.isfinite(self.time_limit_s) and self.time_limit_s > 0.0):
            raise ConfigError(f"--time-limit {self.time_limit_s}: must be > 0")
        if self.seed < 0:
            raise ConfigError(f"--seed {self.seed}: must be >= 0")
        try:
            parse_deadband(self.deadband)
        except ValueError as exc:
            raise ConfigError(str(exc)) from None

    def band(self, cfg: Config) -> Deadband:
        return parse_deadband(self.deadband, cfg.deadband.delta_min)


def apply_options(cfg: Config, opts: SessionOptions) -> Config:
    """The options win over the config for the keys they name."""
    band = opts.band(cfg)
    return dataclasses.replace(
        cfg,
        sonar=dataclasses.replace(cfg.sonar, noise_std_m=opts.noise_m),
        session=dataclasses.replace(cfg.session, rate_hz=opts.rate_hz, time_limit_s=opts.time_limit_s),
        deadband=dataclasses.replace(cfg.deadband, kind=band.kind,
                                     delta=band.delta if band.kind == "constant" else cfg.deadband.delta,
                                     epsilon=band.epsilon if band.kind == "relative" else cfg.deadband.epsilon),
    )
