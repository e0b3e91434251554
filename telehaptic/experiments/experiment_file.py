"""Experiments: a grid of simulated sessions from a TOML file, run in parallel,
appended run by run to DIR/results.jsonl so that nothing finished is lost.

File format (config/experiments/thesis.toml is the reference):

    name = "thesis"
    [defaults]                 # any set key, for every set
    maps = ["map1", "map2", "map3"]
    [[sets]]
    name = "set1"              # required, unique
    title = "..."
    runs = 20                  # seeds seed_start ... seed_start + runs - 1
    delays_ms = [0.0]          # sweeps: every combination is a cell
    deadbands = ["none"]

Sweeps: maps, algorithms, delays_ms, jitters_ms, losses, deadbands,
noises_m, rates_hz. Scalars: runs, seed_start, time_limit_s, title, `profile`
(the named profile the runs start from, as --profile: "default" unless given)
and `set` (a list of config overrides, as --set, applied over the profile); a
set's `set` adds to the defaults' `set` (applied after it), so that one
profile can be varied one key per set (config/experiments/ablation.toml).
"""

from __future__ import annotations

import itertools
import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from telehaptic.common.config_dict import suggest
from telehaptic.common.errors import ConfigError
from telehaptic.configfile import DEFAULT_PROFILE, data_path, load_config, read_profile, read_toml, shipped_or_file
from telehaptic.maps_io import load_map
from telehaptic.session import SessionOptions

SWEEPS = {  # file key -> (SessionOptions field, element type)
    "maps": ("map", str),
    "algorithms": ("algorithm", str),
    "delays_ms": ("delay_ms", float),
    "jitters_ms": ("jitter_ms", float),
    "losses": ("loss", float),
    "deadbands": ("deadband", str),
    "noises_m": ("noise_m", float),
    "rates_hz": ("rate_hz", float),
}
MAX_RUNS = 1_000_000  # a week of this machine at 2 runs/s
SCALARS = {
    "name": str,
    "title": str,
    "runs": int,
    "seed_start": int,
    "time_limit_s": float,
    "profile": str,
    "set": list,
}
SET_DEFAULTS: dict[str, Any] = {
    "algorithms": ["prf"],
    "delays_ms": [0.0],
    "jitters_ms": [0.0],
    "losses": [0.0],
    "deadbands": ["none"],
    "noises_m": [0.0],
    "rates_hz": [20.0],
    "seed_start": 0,
    "time_limit_s": 120.0,
    "set": [],
    "title": "",
    "profile": DEFAULT_PROFILE,
}


@dataclass(frozen=True)
class Task:
    """One run of the grid."""

    set_name: str
    options: tuple[tuple[str, Any], ...]  # SessionOptions fields
    overrides: tuple[str, ...]

    @property
    def key(self) -> str:
        return json.dumps([self.set_name, dict(self.options), list(self.overrides)], sort_keys=True)


@dataclass(frozen=True)
class Experiment:
    name: str
    description: str
    sets: tuple[dict[str, Any], ...]
    tasks: tuple[Task, ...] = field(repr=False)


def _check_value(value: Any, kind: type, where: str, source: str) -> Any:
    if kind is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ConfigError(f"{source}: {where} = {value!r}: must be a number")
        return float(value)
    if kind is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(f"{source}: {where} = {value!r}: must be an integer")
        return value
    if not isinstance(value, kind):
        raise ConfigError(f"{source}: {where} = {value!r}: must be a {kind.__name__}")
    return value


def _check_set(body: Any, where: str, source: str) -> dict[str, Any]:
    if not isinstance(body, dict):
        raise ConfigError(f"{source}: {where} must be a table")
    out: dict[str, Any] = {}
    for key, value in body.items():
        if key in SWEEPS:
            if not isinstance(value, list):
                raise ConfigError(f"{source}: {where}.{key} must be a list")
            if not value:
                raise ConfigError(f"{source}: {where}.{key} is an empty sweep: it would give no runs")
            out[key] = [_check_value(v, SWEEPS[key][1], f"{where}.{key}", source) for v in value]
        elif key in SCALARS:
            out[key] = _check_value(value, SCALARS[key], f"{where}.{key}", source)
        else:
            raise ConfigError(f"{source}: unknown key '{where}.{key}'{suggest(key, list(SWEEPS) + list(SCALARS))}")
    return out


def experiment_path(name_or_file: str) -> Path:
    """An experiment file, or the name of a shipped one (`smoke`, `thesis`: config/experiments/),
    as `--map` takes a shipped map's name: what an image, which has no checkout, is given."""
    path = shipped_or_file("experiments", name_or_file)
    if path is not None:
        return path
    names = ", ".join(sorted(p.stem for p in data_path("experiments").glob("*.toml") if p.stem != "thesis_results"))
    raise ConfigError(f"{name_or_file}: not a shipped experiment ({names}) nor an existing file")


def load_experiment(path: Path, profile: str | None = None) -> Experiment:
    """Read and validate an experiment file; every run's options are checked here,
    before any run starts (maps loaded, deadbands parsed, overrides applied).
    `profile` (--profile) replaces the profile every set names."""
    source = str(path)
    data = read_toml(path)
    for key in data:
        if key not in ("name", "description", "defaults", "sets"):
            raise ConfigError(
                f"{source}: unknown key '{key}'{suggest(key, ['name', 'description', 'defaults', 'sets'])}"
            )
    name = data.get("name", Path(path).stem)
    defaults = _check_set(data.get("defaults", {}), "defaults", source)
    raw_sets = data.get("sets")
    if not isinstance(raw_sets, list) or not raw_sets:
        raise ConfigError(f"{source}: no [[sets]]: an experiment needs at least one set")
    sets: list[dict] = []
    tasks: list[Task] = []
    seen: set[str] = set()
    for i, raw in enumerate(raw_sets):
        body = _set_body(_check_set(raw, f"sets[{i}]", source), defaults, profile)
        where = f"{source}: sets[{i}]"
        set_name = body.get("name")
        if not set_name:
            raise ConfigError(f"{where} has no name")
        if set_name in seen:
            raise ConfigError(f"{source}: two sets are named '{set_name}'")
        seen.add(set_name)
        if "maps" not in body:
            raise ConfigError(f"{where} ({set_name}) has no maps")
        if body.get("runs") is None or body["runs"] < 1:
            raise ConfigError(f"{where}.runs must be an integer >= 1")
        tasks += _set_tasks(body, f"{where} ({set_name})", source, len(tasks), profile is None)
        sets.append(body)
    return Experiment(name, str(data.get("description", "")), tuple(sets), tuple(tasks))


def _set_body(own: dict[str, Any], defaults: dict[str, Any], profile: str | None) -> dict[str, Any]:
    """A set as it runs: the set's keys over the defaults' over SET_DEFAULTS; overrides add up,
    the defaults' first, the set's after them (the later one wins); --profile replaces its profile."""
    body = {**SET_DEFAULTS, **defaults, **own}
    body["set"] = [*defaults.get("set", []), *own.get("set", [])]
    if profile is not None:
        body["profile"] = profile
    return body


def _set_tasks(body: dict[str, Any], where: str, source: str, before: int, named_in_file: bool) -> list[Task]:
    """Every run of one set, each checked (its profile, overrides, maps and options) before any starts."""
    runs = body["runs"]
    overrides = tuple(str(o) for o in body["set"])
    try:
        read_profile(body["profile"], "profile =" if named_in_file else "--profile")
        cfg = load_config(overrides=overrides, profile=body["profile"])
        for m in body["maps"]:
            load_map(m, cfg.robot.body_radius_m)
    except ConfigError as exc:
        raise ConfigError(f"{where}: {exc}") from None
    sweep_keys = list(SWEEPS)
    size = runs * math.prod(len(body[k]) for k in sweep_keys)
    if before + size > MAX_RUNS:  # checked before the grid is built (1e9 runs: MemoryError)
        raise ConfigError(f"{source}: {before + size:,} runs: at most {MAX_RUNS:,} in one experiment")
    tasks = []
    for combo in itertools.product(*(body[k] for k in sweep_keys)):
        for seed in range(body["seed_start"], body["seed_start"] + runs):
            opts = {SWEEPS[k][0]: v for k, v in zip(sweep_keys, combo, strict=True)}
            opts.update(seed=seed, time_limit_s=body["time_limit_s"], profile=body["profile"])
            try:
                SessionOptions(**opts)
            except ConfigError as exc:
                raise ConfigError(f"{where}: {exc}") from None
            tasks.append(Task(body["name"], tuple(sorted(opts.items())), overrides))
    return tasks
