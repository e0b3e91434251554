"""The thesis's grid through each place a sweep runs: this machine's processes and a Dask
scheduler with two workers on loopback, against the commit before the Dask executor.

    .venv/bin/python -m bench.sweeps

`telehaptic experiment config/experiments/thesis.toml --no-figures` (900 runs; the figures'
re-runs are the same work everywhere), once each, one after another: on BEFORE (`--jobs 2`,
its code taken from git and run on this venv: bench/realtime_factor.before_env), on this
commit with `--jobs 2`, and with `--cluster` on a `dask scheduler` and two `dask worker`
processes (one thread each, no nanny) started here on loopback. Says whether results.jsonl
is the same bytes local and on the cluster. Prints a Markdown table for BENCHMARKS.md.
"""

from __future__ import annotations

import os
import socket
import subprocess
import sys
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from bench.grid import ROOT
from bench.realtime_factor import before_env
from bench.startup import wall_s

BEFORE = "d9e47f7"  # the last commit before the Dask executor
GRID = "config/experiments/thesis.toml"
WORKERS = 2


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@contextmanager
def loopback_cluster(workers: int = WORKERS) -> Iterator[str]:
    """A Dask scheduler and `workers` single-threaded workers on loopback: its address."""
    dask = str(Path(sys.executable).with_name("dask"))
    address = f"tcp://127.0.0.1:{_free_port()}"
    port = address.rsplit(":", 1)[1]
    procs = [
        subprocess.Popen(
            [dask, "scheduler", "--host", "127.0.0.1", "--port", port, "--no-dashboard"],
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
        )
    ]
    worker = [dask, "worker", address, "--no-nanny", "--nthreads", "1", "--no-dashboard"]
    procs += [subprocess.Popen(worker, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL) for _ in range(workers)]
    try:
        from distributed import Client

        with Client(address, timeout=60, set_as_default=False) as client:
            client.wait_for_workers(workers, timeout=60)
        yield address
    finally:
        for proc in procs:
            proc.kill()
            proc.wait()


def sweeps_table() -> str:
    script = str(Path(sys.executable).with_name("telehaptic"))
    here = {**os.environ}
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        t = Path(tmp)
        env = before_env(t / "before", BEFORE)
        argv = [script, "experiment", GRID, "--no-figures", "--out"]
        before = wall_s([*argv, str(t / "a"), "--jobs", "2"], env, t / "before" / "src")
        rows.append((f"{BEFORE} (before), `--jobs 2`", before))
        rows.append(("this commit, `--jobs 2`", wall_s([*argv, str(t / "b"), "--jobs", "2"], here, ROOT)))
        with loopback_cluster() as address:
            cluster = wall_s([*argv, str(t / "c"), "--cluster", address], here, ROOT)
        rows.append(("this commit, `--cluster` (a scheduler and 2 workers on loopback)", cluster))
        same = (t / "b" / "results.jsonl").read_bytes() == (t / "c" / "results.jsonl").read_bytes()
    base = rows[0][1]
    lines = ["| where | the grid, s | against before |", "|---|---|---|"]
    lines += [f"| {name} | {wall:.0f} | ×{wall / base:.2f} |" for name, wall in rows]
    return (
        f"`telehaptic experiment {GRID} --no-figures` (900 runs), once each, one after another; "
        f"results.jsonl local and on the cluster {'the same bytes' if same else 'DIFFER'}:\n\n"
        + "\n".join(lines)
        + "\n"
    )


def main() -> int:
    print(sweeps_table(), end="")
    return 0


if __name__ == "__main__":
    sys.exit(main())
