"""The configuration to and from plain dicts (TOML tables): each key checked against its
declared range or choices, an unknown key named with the nearest known one, one line each."""

from __future__ import annotations

import dataclasses
import difflib
import math
from collections.abc import Mapping
from typing import Any

from .config import (
    AutomatonConfig,
    Config,
    DeadbandConfig,
    LinkConfig,
    OperatorConfig,
    PrfConfig,
    ReconstructionConfig,
    RobotConfig,
    SecurityConfig,
    SessionConfig,
    SonarConfig,
    TransportConfig,
    VfhConfig,
    WaveConfig,
    WheelConfig,
)
from .errors import ConfigError

# --- field declarations --------------------------------------------------


_SECTION_TYPES = {
    "robot": RobotConfig,
    "sonar": SonarConfig,
    "prf": PrfConfig,
    "vfh": VfhConfig,
    "automaton": AutomatonConfig,
    "operator": OperatorConfig,
    "wheel": WheelConfig,
    "wave": WaveConfig,
    "deadband": DeadbandConfig,
    "reconstruction": ReconstructionConfig,
    "session": SessionConfig,
    "link": LinkConfig,
    "transport": TransportConfig,
    "security": SecurityConfig,
}


def suggest(name: str, allowed: list[str]) -> str:
    close = difflib.get_close_matches(name, allowed, n=1)
    return f" (did you mean '{close[0]}'?)" if close else ""


def _allowed_text(meta: Mapping[str, Any]) -> str:
    kind = meta["kind"]
    if kind == "choice":
        return "one of " + ", ".join(repr(c) for c in meta["choices"])
    if kind == "text":
        return "a non-empty string"
    if kind == "texts":
        return "a list of strings"
    if kind == "bool":
        return "true or false"
    if kind == "path":
        return 'a file\'s path (a string; "" for none)'
    if kind == "windows":
        return "a list of [start_s, end_s] pairs with 0 <= start < end"
    lo, hi = meta.get("lo"), meta.get("hi")
    what = {"num": "a number", "int": "an integer", "vec": f"a list of {meta.get('length')} numbers"}[kind]
    if lo is not None and hi is not None:
        bound = f" in {'(' if meta.get('lo_open') else '['}{lo}, {hi}]"
    elif lo is not None:
        bound = f" {'>' if meta.get('lo_open') else '>='} {lo}"
    elif hi is not None:
        bound = f" <= {hi}"
    else:
        bound = ""
    return what + bound


def _in_range(x: float, meta: Mapping[str, Any]) -> bool:
    lo, hi = meta.get("lo"), meta.get("hi")
    if not math.isfinite(x):
        return False
    if lo is not None and (x < lo or (meta.get("lo_open") and x == lo)):
        return False
    return not (hi is not None and x > hi)


def _is_number(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def _convert(value: Any, meta: Mapping[str, Any]) -> Any:
    """Return the typed value, or raise ValueError when it is not allowed."""
    kind = meta["kind"]
    if kind == "num":
        if not _is_number(value) or not _in_range(float(value), meta):
            raise ValueError
        return float(value)
    if kind == "int":
        if isinstance(value, bool) or not isinstance(value, int) or not _in_range(value, meta):
            raise ValueError
        return value
    if kind == "choice":
        if value not in meta["choices"]:
            raise ValueError
        return value
    if kind == "text":
        if not isinstance(value, str) or not value:
            raise ValueError
        return value
    if kind == "bool":
        if not isinstance(value, bool):
            raise ValueError
        return value
    if kind == "path":
        if not isinstance(value, str):
            raise ValueError
        return value
    if kind == "texts":
        if not isinstance(value, (list, tuple)) or not all(isinstance(v, str) and v for v in value):
            raise ValueError
        return tuple(value)
    if kind == "windows":
        if not isinstance(value, (list, tuple)):
            raise ValueError
        pairs = []
        for pair in value:
            if (
                not isinstance(pair, (list, tuple))
                or len(pair) != 2
                or not all(_is_number(v) for v in pair)
                or not (0.0 <= float(pair[0]) < float(pair[1]) and math.isfinite(float(pair[1])))
            ):
                raise ValueError
            pairs.append((float(pair[0]), float(pair[1])))
        return tuple(pairs)
    if kind == "vec":
        if (
            not isinstance(value, (list, tuple))
            or len(value) != meta["length"]
            or not all(_is_number(v) and _in_range(float(v), meta) for v in value)
        ):
            raise ValueError
        return tuple(float(v) for v in value)
    raise AssertionError(kind)


def section_from_dict(
    cls: type, section: str, data: Mapping[str, Any], source: str, origins: Mapping[str, str] | None = None
) -> Any:
    """Build one section dataclass from a dict, refusing unknown keys.

    `origins` maps "section.key" to the file (or option) that set it, so that
    an error names the layer the bad value came from.
    """
    origins = origins or {}
    fields = {f.name: f for f in dataclasses.fields(cls)}
    for key in data:
        if key not in fields:
            raise ConfigError(f"{source}: unknown key '{section}.{key}'{suggest(key, list(fields))}")
    kwargs = {}
    for name, f in fields.items():
        if name not in data:
            raise ConfigError(f"{source}: missing key '{section}.{name}' ({_allowed_text(f.metadata)})")
        try:
            kwargs[name] = _convert(data[name], f.metadata)
        except ValueError:
            where = origins.get(f"{section}.{name}", source)
            raise ConfigError(
                f"{where}: {section}.{name} = {data[name]!r}: must be {_allowed_text(f.metadata)}"
            ) from None
    return cls(**kwargs)


def config_from_dict(
    data: Mapping[str, Any], source: str = "<config>", origins: Mapping[str, str] | None = None
) -> Config:
    """Validate a whole configuration dict (all sections present)."""
    for section in data:
        if section not in _SECTION_TYPES:
            raise ConfigError(f"{source}: unknown section '[{section}]'{suggest(section, list(_SECTION_TYPES))}")
    sections = {}
    for section, cls in _SECTION_TYPES.items():
        body = data.get(section)
        if not isinstance(body, Mapping):
            raise ConfigError(f"{source}: missing section '[{section}]'")
        sections[section] = section_from_dict(cls, section, body, source, origins)
    try:
        return Config(**sections)
    except ConfigError as exc:
        raise ConfigError(f"{source}: {exc}") from None


def _plain(value: Any) -> Any:
    return [_plain(v) for v in value] if isinstance(value, (tuple, list)) else value


def config_to_dict(cfg: Config) -> dict[str, dict[str, Any]]:
    """The inverse of `config_from_dict` (tuples become lists)."""
    out: dict[str, dict[str, Any]] = {}
    for f in dataclasses.fields(cfg):
        sec = getattr(cfg, f.name)
        out[f.name] = {k: _plain(v) for k, v in dataclasses.asdict(sec).items()}
    return out
