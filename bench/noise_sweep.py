"""BENCHMARKS.md's figure of config/experiments/noise_fine.toml: 10,080 runs, the goal and
collision rates against sonar noise in steps of 0.025 m, each with its 95 % interval.

    python -m bench.regen noise-fine

Each entry pools maps 2 and 3 (120 runs: 60 seeds a map); the cells of each map, with the
time to goal and the reduction, are the experiment's tables.md ("Every cell")."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from bench.grid import table
from telehaptic.results.intervals import wilson_pct

COLUMNS = (("prf", 0.0), ("prf", 200.0), ("vfh", 0.0), ("vfh", 200.0))
NAMES = {"prf": "PRF", "vfh": "VFH+"}


def rate(runs: list[dict[str, Any]], field: str) -> str:
    """`k/n = p % (lo–hi)`: the runs where `field` holds, with Wilson's 95 % interval."""
    k, n = sum(bool(s[field]) for s in runs), len(runs)
    lo, hi = wilson_pct(k, n)
    return f"{100 * k / n:.0f} ({lo:.0f}–{hi:.0f})"


def noise_table(runs: list[dict[str, Any]], field: str) -> str:
    """One row per noise level, one column per algorithm and delay."""
    noises = sorted({float(s["noise_m"]) for s in runs})
    head = ("σ m", *(f"{NAMES[a]}, {d:g} ms" for a, d in COLUMNS))
    rows = []
    for sigma in noises:
        row = [f"{sigma:g}"]
        for alg, delay in COLUMNS:
            cell = [s for s in runs if (s["algorithm"], s["delay_ms"], s["noise_m"]) == (alg, delay, sigma)]
            row.append(rate(cell, field) if cell else "—")
        rows.append(row)
    return table(head, rows)


def noise_fine_figure(out: Path) -> str:
    """The figure's Markdown from an experiment folder of noise_fine.toml."""
    rows = [json.loads(line) for line in (out / "results.jsonl").open()]
    runs = [r["summary"] for r in rows if "summary" in r]
    failed = len(rows) - len(runs)
    maps = " and ".join(sorted({s["map"] for s in runs}))
    per_entry = len(runs) // (len(COLUMNS) * len({float(s["noise_m"]) for s in runs}))
    return (
        f"`telehaptic experiment config/experiments/noise_fine.toml`: {len(rows):,} runs "
        f"({failed} failed). "
        f"{maps} pooled ({per_entry} runs an entry), deadband {runs[0]['deadband']}, time limit 120 s; "
        "% of runs with the 95 % interval (Wilson's score) in brackets.\n\n"
        "Reached the goal:\n\n"
        + noise_table(runs, "reached_goal")
        + "\nEnded in a collision:\n\n"
        + noise_table(runs, "collided")
    )
