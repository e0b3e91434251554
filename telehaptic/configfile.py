"""Reading and layering configuration files (the I/O edge of common.config)."""

from __future__ import annotations

import hashlib
import json
import os
import stat
import tomllib
from collections.abc import Iterable
from importlib import resources
from pathlib import Path
from typing import Any

from telehaptic.common.config import Config
from telehaptic.common.config_dict import config_from_dict, config_to_dict, suggest
from telehaptic.common.errors import ConfigError


def data_path(*parts: str) -> Path:
    """A file shipped in the `config/` folder (installed as telehaptic.config)."""
    return Path(str(resources.files("telehaptic.config").joinpath(*parts)))


def shipped_or_file(folder: str, name_or_file: str) -> Path | None:
    """`name_or_file` if it exists, else the shipped `config/FOLDER/NAME.toml` of that name
    (a name, not a path out of the folder), else None: what `--map map2` and `experiment
    smoke` take."""
    path = Path(name_or_file)
    if path.exists():
        return path
    shipped = data_path(folder, f"{name_or_file}.toml")
    if name_or_file and not name_or_file.endswith(".toml") and ".." not in path.parts and shipped.is_file():
        return shipped
    return None


DEFAULTS = data_path("defaults.toml")


MAX_TOML_BYTES = 1 << 20  # a config, map or experiment file: the shipped ones are < 20 kB


def read_toml(path: Path) -> dict[str, Any]:
    """Parse a TOML file, turning every failure into one ConfigError line. Regular files
    only, and at most MAX_TOML_BYTES: a FIFO would block, /dev/zero read for ever."""
    try:
        st = os.stat(path)
        if stat.S_ISDIR(st.st_mode):
            raise ConfigError(f"{path}: is a directory, not a TOML file")
        if not stat.S_ISREG(st.st_mode):
            raise ConfigError(f"{path}: not a regular file (a FIFO, a device?)")
        with open(path, "rb") as fh:
            data = fh.read(MAX_TOML_BYTES + 1)
        if len(data) > MAX_TOML_BYTES:
            raise ConfigError(f"{path}: larger than {MAX_TOML_BYTES >> 20} MB, not a telehaptic file")
        return tomllib.loads(data.decode("utf-8"))
    except FileNotFoundError:
        raise ConfigError(f"{path}: no such file") from None
    except OSError as exc:
        raise ConfigError(f"{path}: cannot read ({exc.strerror})") from None
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise ConfigError(f"{path}: not valid TOML ({exc})") from None
    except RecursionError:
        raise ConfigError(f"{path}: not valid TOML (nested too deeply)") from None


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


def layer(base: dict[str, Any], over: dict[str, Any], source: str, origins: dict[str, str]) -> dict[str, Any]:
    """`over` on top of `base`; only keys the defaults know may be set."""
    out = {k: dict(v) for k, v in base.items()}
    for section, body in over.items():
        if section not in out:
            raise ConfigError(f"{source}: unknown section '[{section}]'{suggest(section, list(out))}")
        if not isinstance(body, dict):
            raise ConfigError(f"{source}: '{section}' must be a [section] table")
        for key, value in body.items():
            if key not in out[section]:
                raise ConfigError(f"{source}: unknown key '{section}.{key}'{suggest(key, list(out[section]))}")
            out[section][key] = value
            origins[f"{section}.{key}"] = source
    return out


Layer = tuple[str, dict[str, dict[str, Any]]]  # (where it came from, {section: {key: value}})

# What `run`, `slave` and `master` start from, below the user's files: the thesis's
# 200 ms of delay (docs/contract.md: --delay-ms defaults to 200 for run).
DISTRIBUTED_LAYER: Layer = ("the distributed default (link.delay_ms = 200)", {"link": {"delay_ms": 200.0}})

# The defaults are the best profile we know; the others are named files in config/profiles/
DEFAULT_PROFILE = "default"


def profile_names() -> list[str]:
    """The profiles `--profile` knows: the defaults, then config/profiles/NAME.toml by name."""
    files = sorted(p.stem for p in data_path("profiles").glob("*.toml"))
    return [DEFAULT_PROFILE, *files]


def read_profile(name: str, what: str = "--profile") -> tuple[str, Layer | None]:
    """A named profile: its description and its layer over the defaults (None for the
    defaults themselves). An unknown name is one line that lists the known ones (`what`: where
    the name came from)."""
    known = profile_names()
    if name not in known:
        raise ConfigError(f"{what} {name}: no such profile{suggest(name, known)}; known: {', '.join(known)}")
    if name == DEFAULT_PROFILE:
        return "the defaults: the best configuration we know for a user driving a robot", None
    path = data_path("profiles", f"{name}.toml")
    data = read_toml(path)
    description = data.pop("description", "")
    for key, value in data.items():
        if not isinstance(value, dict):
            raise ConfigError(f"{path}: unknown key '{key}' (a profile holds [sections] and a description)")
    return str(description), (f"--profile {name}", data)


def load_config(
    files: Iterable[Path | str] = (),
    overrides: Iterable[str] = (),
    options: Iterable[Layer] = (),
    base: Layer | None = None,
    profile: str = DEFAULT_PROFILE,
) -> Config:
    """The validated configuration, layered in this order (the last wins): the defaults,
    the named profile, the command's base (`run`'s 200 ms), each --config file, each --set,
    each dedicated option (`SessionOptions.layers`: --delay-ms, --rate-hz, ...)."""
    origins: dict[str, str] = {}
    data = read_toml(DEFAULTS)
    named = read_profile(profile)[1]
    for extra in (named, base):
        if extra is not None:
            data = layer(data, extra[1], extra[0], origins)
    for path in files:
        data = layer(data, _config_layer(Path(path)), str(path), origins)
    for text in overrides:
        data = layer(data, parse_override(text), f"--set {text}", origins)
    for source, body in options:
        data = layer(data, body, source, origins)
    return config_from_dict(data, str(DEFAULTS), origins)


def _config_layer(path: Path) -> dict[str, Any]:
    """A --config file; an experiment file given there is told apart (it names a profile)."""
    data = read_toml(path)
    if "sets" in data:
        raise ConfigError(
            f"{path}: an experiment file, not a configuration: run it with `telehaptic experiment {path}`, "
            "or take the profile it names with --profile"
        )
    return data


def config_hash(cfg: Config) -> str:
    """A short hash of the whole merged configuration (the summary's `config_hash`): two
    runs with the same hash ran on the same configuration, to the last key."""
    return hashlib.sha256(config_toml(cfg).encode()).hexdigest()[:8]


def profile_hash(name: str) -> str:
    """The hash of a named profile as it is merged over the defaults, without any option."""
    return config_hash(load_config(profile=name))


def config_toml(cfg: Config) -> str:
    """The whole configuration as TOML that `--config` reads back to the same Config."""
    out = []
    for section, body in config_to_dict(cfg).items():
        out.append(f"[{section}]")
        out += [f"{k} = {_toml_value(v)}" for k, v in body.items()]
        out.append("")
    return "\n".join(out)


def _toml_value(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    if isinstance(value, float):
        return repr(value)  # shortest round-trip form; TOML reads it back exactly
    return json.dumps(value)
