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

import contextlib
import itertools
import json
import math
import os
import sys
import time
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from dataclasses import dataclass, field
from multiprocessing import get_context
from pathlib import Path
from typing import Any

from telehaptic.chatter import SAY
from telehaptic.common.config import suggest
from telehaptic.common.errors import ConfigError
from telehaptic.configfile import DEFAULT_PROFILE, load_config, read_profile, read_toml
from telehaptic.files import AppendLog, UsageError, check_free_space
from telehaptic.lifecycle import die_with_parent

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


def load_experiment(path: Path, profile: str | None = None) -> Experiment:
    """Read and validate an experiment file; every run's options are checked here,
    before any run starts (maps loaded, deadbands parsed, overrides applied).
    `profile` (--profile) replaces the profile every set names."""
    from telehaptic.maps_io import load_map
    from telehaptic.session import SessionOptions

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
        own = _check_set(raw, f"sets[{i}]", source)
        body = {**SET_DEFAULTS, **defaults, **own}
        # overrides add up: the defaults' first, the set's after them (the later one wins)
        body["set"] = [*defaults.get("set", []), *own.get("set", [])]
        if profile is not None:
            body["profile"] = profile
        set_name = body.get("name")
        if not set_name:
            raise ConfigError(f"{source}: sets[{i}] has no name")
        if set_name in seen:
            raise ConfigError(f"{source}: two sets are named '{set_name}'")
        seen.add(set_name)
        if "maps" not in body:
            raise ConfigError(f"{source}: sets[{i}] ({set_name}) has no maps")
        runs = body.get("runs")
        if runs is None or runs < 1:
            raise ConfigError(f"{source}: sets[{i}].runs must be an integer >= 1")
        overrides = tuple(str(o) for o in body["set"])
        try:
            read_profile(body["profile"], "profile =" if profile is None else "--profile")
            cfg = load_config(overrides=overrides, profile=body["profile"])
        except ConfigError as exc:
            raise ConfigError(f"{source}: sets[{i}] ({set_name}): {exc}") from None
        for m in body["maps"]:
            try:
                load_map(m, cfg.robot.body_radius_m)
            except ConfigError as exc:
                raise ConfigError(f"{source}: sets[{i}] ({set_name}): {exc}") from None
        sweep_keys = list(SWEEPS)
        size = runs * math.prod(len(body[k]) for k in sweep_keys)
        if len(tasks) + size > MAX_RUNS:  # checked before the grid is built (1e9 runs: MemoryError)
            raise ConfigError(f"{source}: {len(tasks) + size:,} runs: at most {MAX_RUNS:,} in one experiment")
        for combo in itertools.product(*(body[k] for k in sweep_keys)):
            for seed in range(body["seed_start"], body["seed_start"] + runs):
                opts = {SWEEPS[k][0]: v for k, v in zip(sweep_keys, combo, strict=True)}
                opts.update(seed=seed, time_limit_s=body["time_limit_s"], profile=body["profile"])
                try:
                    SessionOptions(**opts)
                except ConfigError as exc:
                    raise ConfigError(f"{source}: sets[{i}] ({set_name}): {exc}") from None
                tasks.append(Task(set_name, tuple(sorted(opts.items())), overrides))
        sets.append(body)
    return Experiment(name, str(data.get("description", "")), tuple(sets), tuple(tasks))


# --- running -------------------------------------------------------------------

_CACHE: dict[Any, Any] = {}


def run_task(task: Task) -> dict[str, Any]:
    """Run one grid cell's seed in this process (config and maps cached)."""
    from telehaptic.drivers.sim import run_sim
    from telehaptic.maps_io import load_map
    from telehaptic.session import SessionOptions

    opts = SessionOptions(**dict(task.options))
    cfg = _CACHE.get(("cfg", opts.profile, task.overrides))
    if cfg is None:
        cfg = _CACHE[("cfg", opts.profile, task.overrides)] = load_config(
            overrides=task.overrides, profile=opts.profile
        )
    spec = _CACHE.get(("map", opts.map))
    if spec is None:
        spec = _CACHE[("map", opts.map)] = load_map(opts.map, cfg.robot.body_radius_m)
    return run_sim(opts, cfg, spec)


def _safe_run(task: Task) -> dict[str, Any]:
    try:
        return {"key": task.key, "set": task.set_name, "summary": run_task(task)}
    except Exception as exc:  # noqa: BLE001 - a failing run is recorded, the grid goes on
        return {
            "key": task.key,
            "set": task.set_name,
            "options": dict(task.options),
            "error": f"{type(exc).__name__}: {exc}",
        }


def read_done(jsonl: Path) -> dict[str, dict[str, Any]]:
    """Finished runs by key; a torn last line (a crash mid-write) is ignored."""
    done: dict[str, dict[str, Any]] = {}
    if not jsonl.exists():
        return done
    with open(jsonl) as fh:
        for line in fh:
            try:
                rec = json.loads(line)
            except json.JSONDecodeError:
                continue
            if isinstance(rec, dict) and "key" in rec:
                done[rec["key"]] = rec
    return done


class Progress:
    """A one-line progress bar on stderr: runs done, failures, ETA."""

    def __init__(self, total: int, already: int) -> None:
        self.total, self.done, self.failed = total, already, 0
        self.start = time.monotonic()
        self.fresh = 0
        self.tty = sys.stderr.isatty()
        self.last_print = 0.0

    def update(self, failed: bool) -> None:
        self.done += 1
        self.fresh += 1
        self.failed += int(failed)
        now = time.monotonic()
        if self.tty or now - self.last_print > 10.0 or self.done == self.total:
            self.last_print = now
            rate = self.fresh / max(now - self.start, 1e-9)
            eta = (self.total - self.done) / rate if rate > 0 else float("inf")
            width = 30
            filled = int(width * self.done / self.total)
            bar = "#" * filled + "-" * (width - filled)
            line = f"[{bar}] {self.done}/{self.total} runs, {self.failed} failed, {rate:.1f} runs/s, ETA {eta:4.0f} s"
            sys.stderr.write(("\r" + line) if self.tty else (line + "\n"))
            sys.stderr.flush()

    def close(self) -> None:
        if self.tty:
            sys.stderr.write("\n")


def write_set_configs(exp: Experiment, out: Path) -> None:
    """DIR/config/<set>.toml: each set's merged configuration (the runs' options,
    which vary in the grid, are in each result), so any run can be repeated."""
    from telehaptic.configfile import config_toml
    from telehaptic.files import write_atomically

    for body in exp.sets:
        write_atomically(
            str(out / "config" / f"{body['name']}.toml"),
            config_toml(load_config(overrides=tuple(str(o) for o in body["set"]), profile=body["profile"])),
        )


def worker_pool(jobs: int) -> ProcessPoolExecutor:
    """`jobs` worker processes that end with this one, killed or not (telehaptic/lifecycle.py)."""
    ctx = get_context("fork") if sys.platform.startswith("linux") else get_context("spawn")
    return ProcessPoolExecutor(max_workers=jobs, mp_context=ctx, initializer=die_with_parent, initargs=(os.getpid(),))


def run_experiment(exp: Experiment, out: Path, jobs: int, resume: bool) -> list[dict[str, Any]]:
    """Run what is not done yet; returns every record in grid order."""
    out.mkdir(parents=True, exist_ok=True)
    jsonl = out / "results.jsonl"
    done = read_done(jsonl)
    if done and not resume:
        raise ConfigError(
            f"{out}: already holds {len(done)} finished runs; pass --resume to go on, or choose another --out"
        )
    # a record is a few kB: refuse a disk that cannot hold a handful, before any run
    check_free_space(out, 256_000, "an experiment", "free space, or choose another --out")
    log = AppendLog(jsonl)
    if log.dropped_bytes:
        done = read_done(jsonl)  # the torn record (whole but for its newline, perhaps) runs again
        SAY.warning(
            f"telehaptic experiment: dropped a torn last line of {jsonl} ({log.dropped_bytes} bytes, a run cut "
            "off mid-write); that run goes again",
        )
    todo = [t for t in exp.tasks if t.key not in done]
    progress = Progress(len(exp.tasks), len(exp.tasks) - len(todo))
    with contextlib.closing(log):
        write_set_configs(exp, out)

        def record(rec: dict[str, Any]) -> None:
            try:
                log.append(json.dumps(rec))
            except UsageError as exc:  # a full disk: what is written stays whole
                raise UsageError(
                    f"{exc}; the {len(done)} finished runs before it are kept: free space and go on with --resume"
                ) from None
            done[rec["key"]] = rec
            progress.update("error" in rec)

        if jobs <= 1 or len(todo) <= 1:
            for task in todo:
                record(_safe_run(task))
        else:
            with worker_pool(jobs) as pool:
                pending = set()
                queue = iter(todo)
                try:
                    for task in itertools.islice(queue, jobs * 4):
                        pending.add(pool.submit(_safe_run, task))
                    while pending:
                        finished, pending = wait(pending, return_when=FIRST_COMPLETED)
                        for fut in finished:
                            record(fut.result())
                        for task in itertools.islice(queue, len(finished)):
                            pending.add(pool.submit(_safe_run, task))
                except BaseException:
                    for fut in pending:
                        fut.cancel()
                    pool.shutdown(wait=False, cancel_futures=True)
                    raise
    progress.close()
    return [done[t.key] for t in exp.tasks]
