"""Running the figures' sessions: simulated ones on the experiment's worker pool, distributed
ones as `telehaptic run` processes, and each figure's raw results kept in build/figures/ for
the figures that sum others up (README's headline)."""

from __future__ import annotations

import json
import statistics
import subprocess
import sys
import tempfile
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from telehaptic.experiments.executors import worker_pool
from telehaptic.experiments.experiment_file import Task
from telehaptic.experiments.runs import run_task
from telehaptic.session import SessionOptions

ROOT = Path(__file__).resolve().parent.parent
CACHE = ROOT / "build" / "figures"
MAPS = ("map1", "map2", "map3")
ALGORITHMS = ("prf", "vfh")
PAIRS = tuple((m, a) for m in MAPS for a in ALGORITHMS)


@dataclass(frozen=True)
class Figure:
    """One figure: what makes its block's body (Markdown below the header), whether it is long
    (distributed sessions or whole grids: minutes to an hour, not part of --quick), and the
    profiles it runs on (none for a figure that runs on no configuration)."""

    name: str
    long: bool
    profiles: tuple[str, ...]
    make: Callable[[int], str | dict[str, str]]  # jobs -> the block's body, or each part's: {"NAME.part": body}


def task(opts: SessionOptions, overrides: Sequence[str] = ()) -> Task:
    """A run of the grid, as `telehaptic experiment` builds one."""
    fields = {k: v for k, v in vars(opts).items() if v is not None}
    return Task("figure", tuple(sorted(fields.items())), tuple(overrides))


def sims(tasks: Sequence[Task], jobs: int) -> list[dict[str, Any]]:
    """The summaries of simulated sessions, in the order given (deterministic for their seeds)."""
    if jobs <= 1 or len(tasks) <= 1:
        return [run_task(t) for t in tasks]
    with worker_pool(jobs) as pool:
        return list(pool.map(run_task, tasks, chunksize=max(1, len(tasks) // (4 * jobs))))


def distributed(args: Iterable[str], timeout_s: float = 400.0) -> dict[str, Any]:
    """One `telehaptic run` (loopback, no recording) and its summary."""
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "summary.json"
        cmd = [sys.executable, "-m", "telehaptic", "run", "--no-recording", "--runs-dir", tmp, "--json", str(out)]
        done = subprocess.run([*cmd, *args], capture_output=True, text=True, timeout=timeout_s)
        if done.returncode != 0 or not out.exists():
            raise RuntimeError(f"telehaptic run {' '.join(args)}: exit {done.returncode}: {done.stderr.strip()}")
        return json.loads(out.read_text())


def median(values: Iterable[float]) -> float:
    return statistics.median(list(values))


def keep(name: str, data: Any) -> None:
    """A figure's raw results, for the figures that read them (build/figures/NAME.json)."""
    CACHE.mkdir(parents=True, exist_ok=True)
    (CACHE / f"{name}.json").write_text(json.dumps(data, indent=1) + "\n")


def kept(name: str) -> Any:
    """What `keep` wrote for figure `name`; a clear error when that figure was not made here."""
    path = CACHE / f"{name}.json"
    if not path.exists():
        raise SystemExit(f"regen: {path} is missing: make `python -m bench.regen {name}` first")
    return json.loads(path.read_text())


def table(head: Sequence[str], rows: Iterable[Sequence[object]]) -> str:
    """A Markdown table."""
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    lines += ["| " + " | ".join(str(c) for c in row) + " |" for row in rows]
    return "\n".join(lines) + "\n"
