"""Reading and layering configuration files (the I/O edge of common.config)."""

from __future__ import annotations

import tomllib
from importlib import resources
from pathlib import Path
from typing import Any, Iterable

from telehaptic.common.config import Config, config_from_dict, suggest
from telehaptic.common.errors import ConfigError


def data_path(*parts: str) -> Path:
    """A file shipped in the `config/` folder (installed as telehaptic.config)."""
    return Path(str(resources.files("telehaptic.config").joinpath(*parts)))


DEFAULTS = data_path("defaults.toml")


def read_toml(path: Path) -> dict[str, Any]:
    """Parse a TOML file, turning every failure into one ConfigError line."""
    try:
        with open(path, "rb") as fh:
            return tomllib.load(fh)
    except FileNotFoundError:
        raise ConfigError(f"{path}: no such file") from None
    except IsADirectoryError:
        raise ConfigError(f"{path}: is a directory, not a TOML file") from None
    except OSError as exc:
        raise ConfigError(f"{path}: cannot read ({exc.strerror})") from None
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise ConfigError(f"{path}: not valid TOML ({exc})") from None


def parse_override(text: str) -> dict[str, dict[str, Any]]:
    """One `--set section.key=value` as a layer; the value is read as TOML, else as a string."""
    key, sep, raw = text.partition("=")
    parts = key.strip().split(".")
    if not sep or len(parts) != 2 or not all(parts):
        raise ConfigError(f"--set {text}: expected SECTION.KEY=VALUE, e.g. prf.a_max=2.0")
    try:
        value = tomllib.loads(f"v = {raw.strip()}")["v"]
    except tomllib.TOMLDecodeError:
        value = raw.strip()
    return {parts[0]: {parts[1]: value}}


def layer(base: dict[str, Any], over: dict[str, Any], source: str,
          origins: dict[str, str]) -> dict[str, Any]:
    """`over` on top of `base`; only keys the defaults know may be set."""
    out = {k: dict(v) for k, v in base.items()}
    for section, body in over.items():
        if section not in out:
            raise ConfigError(f"{source}: unknown section '[{section}]'{suggest(section, list(out))}")
        if not isinstance(body, dict):
            raise ConfigError(f"{source}: '{section}' must be a [section] table")
        for key, value in body.items():
            if key not in out[section]:
                raise ConfigError(
                    f"{source}: unknown key '{section}.{key}'{suggest(key, list(out[section]))}")
            out[section][key] = value
            origins[f"{section}.{key}"] = source
    return out


def load_config(files: Iterable[Path | str] = (), overrides: Iterable[str] = ()) -> Config:
    """The validated configuration: defaults, then each file, then each `--set`."""
    origins: dict[str, str] = {}
    data = read_toml(DEFAULTS)
    for path in files:
        data = layer(data, read_toml(Path(path)), str(path), origins)
    for text in overrides:
        data = layer(data, parse_override(text), f"--set {text}", origins)
    return config_from_dict(data, str(DEFAULTS), origins)
