"""Experiments run: the runs of an experiment file (telehaptic.experiments.experiment_file)
in worker processes, appended run by run to DIR/results.jsonl so that nothing finished is
lost; `--resume` goes on from there."""

from __future__ import annotations

import contextlib
import itertools
import json
import os
import sys
import time
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from multiprocessing import get_context
from pathlib import Path
from typing import Any

from telehaptic.chatter import SAY
from telehaptic.common.errors import ConfigError
from telehaptic.configfile import config_toml, load_config
from telehaptic.drivers.sim import run_sim
from telehaptic.experiments.experiment_file import Experiment, Task
from telehaptic.files import AppendLog, UsageError, check_free_space, write_atomically
from telehaptic.lifecycle import die_with_parent
from telehaptic.maps_io import load_map
from telehaptic.session import SessionOptions

# --- running -------------------------------------------------------------------

_CACHE: dict[Any, Any] = {}


def run_task(task: Task) -> dict[str, Any]:
    """Run one grid cell's seed in this process (config and maps cached)."""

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
