"""Experiments run: the runs of an experiment file (telehaptic.experiments.experiment_file)
in batches on this machine's worker processes or a Dask cluster's
(telehaptic.experiments.executors), appended row by row to DIR/results.jsonl by this
process alone so that nothing finished is lost (`--resume` goes on from there), and the
file put in grid order once every run is in."""

from __future__ import annotations

import contextlib
import itertools
import json
import platform
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any

from telehaptic.chatter import SAY
from telehaptic.common.errors import ConfigError
from telehaptic.configfile import config_toml, load_config
from telehaptic.experiments.executors import batches
from telehaptic.experiments.experiment_file import Experiment, Task
from telehaptic.experiments.runs import safe_run
from telehaptic.files import AppendLog, UsageError, check_free_space, write_atomically

if TYPE_CHECKING:
    from telehaptic.experiments.executors import Runner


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


def run_experiment(
    exp: Experiment, out: Path, runner_for: Callable[[], Runner | None], resume: bool
) -> list[dict[str, Any]]:
    """Run what is not done yet on the runner `runner_for` makes (None: in this process),
    asked for only once the folder is checked and something is left to run; returns every
    record in grid order, the order DIR/results.jsonl is left in when the grid is whole."""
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
            if rec["key"] in done:  # a batch the cluster ran twice (a worker lost after it finished)
                return
            try:
                log.append(json.dumps(rec))
            except UsageError as exc:  # a full disk: what is written stays whole
                raise UsageError(
                    f"{exc}; the {len(done)} finished runs before it are kept: free space and go on with --resume"
                ) from None
            done[rec["key"]] = rec
            progress.update("error" in rec)

        runner = runner_for() if todo else None
        if runner is None:
            for task in todo:
                record(safe_run(task))
        else:
            sweep(runner, batches(todo), record)
    progress.close()
    in_order(jsonl, exp, done)
    return [done[t.key] for t in exp.tasks]


def sweep(runner: Runner, queue: list[tuple[Task, ...]], record: Callable[[dict[str, Any]], None]) -> None:
    """Keep `runner.window` batches in flight (a cluster's grows with its workers), record
    each finished batch's rows; on any exception (Ctrl-C among them) submit nothing more
    and wait for nothing."""
    pending: set[Any] = set()
    ahead = iter(queue)
    try:
        pending = {runner.submit(b) for b in itertools.islice(ahead, runner.window)}
        while pending:
            finished, pending = runner.first_done(pending)
            for handle in finished:
                for row in runner.rows(handle):
                    record(row)
            room = max(0, runner.window - len(pending))
            pending |= {runner.submit(b) for b in itertools.islice(ahead, room)}
    except BaseException:
        runner.stop(pending)
        raise
    runner.close()


def in_order(jsonl: Path, exp: Experiment, done: dict[str, dict[str, Any]]) -> None:
    """DIR/results.jsonl rewritten in grid order once every run is in it, so that where and
    in what order the runs ran does not show; rows of runs the file no longer names (it was
    changed before a --resume) go to DIR/results.dropped.jsonl, said once."""
    if not all(t.key in done for t in exp.tasks):
        return
    named = {t.key for t in exp.tasks}
    others = [k for k in done if k not in named]
    if others:
        dropped = jsonl.with_name("results.dropped.jsonl")
        with open(dropped, "a") as fh:
            fh.writelines(json.dumps(done[k]) + "\n" for k in others)
        SAY.warning(
            f"telehaptic experiment: {len(others)} rows of {jsonl} are of runs {exp.name} no longer names "
            f"(the file changed before --resume): moved to {dropped}"
        )
    write_atomically(str(jsonl), "".join(json.dumps(done[t.key]) + "\n" for t in exp.tasks))


def write_provenance(out: Path, ran_on: str, wall_s: float) -> None:
    """DIR/provenance.json: when, with what and where the grid ran; kept apart from the
    results, which do not depend on it."""
    from telehaptic import __version__
    from telehaptic.common.wire import VERSION

    checkout = Path(__file__).resolve().parents[2]
    try:
        argv = ["git", "-C", str(checkout), "rev-parse", "--short", "HEAD"]
        git = subprocess.run(argv, capture_output=True, text=True)
        commit = git.stdout.strip() if git.returncode == 0 else None
    except OSError:  # no git here (an image): an installed package has its version only
        commit = None
    facts = {
        "date_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
        "telehaptic": __version__,
        "wire_protocol": VERSION,
        "commit": commit,
        "ran_on": ran_on,
        "client_host": platform.node(),
        "platform": platform.platform(),
        "python": platform.python_version(),
        "wall_s": round(wall_s, 1),
    }
    write_atomically(str(out / "provenance.json"), json.dumps(facts, indent=1) + "\n")
