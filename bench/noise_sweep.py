"""BENCHMARKS.md's figure of config/experiments/noise_fine.toml: 10,080 runs, the goal and
collision rates against sonar noise in steps of 0.025 m, each with its 95 % interval.

    python -m bench.regen noise-fine

Each entry pools the file's maps (60 seeds a map): the interval treats the pooled runs as
one rate, so it is the interval of the maps' mean rate, not of either map's. The cells of
each map, with the time to goal and its interval, are the experiment's tables.md ("Every
cell")."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from bench.grid import ROOT, table
from telehaptic.configfile import read_toml
from telehaptic.results.intervals import wilson_pct

COLUMNS = (("prf", 0.0), ("prf", 200.0), ("vfh", 0.0), ("vfh", 200.0))
NAMES = {"prf": "PRF", "vfh": "VFH+"}
FILE = ROOT / "config" / "experiments" / "noise_fine.toml"


def rate(runs: list[dict[str, Any]], field: str) -> str:
    """`p (lo–hi)`: the % of runs where `field` holds, with Wilson's 95 % interval."""
    k, n = sum(bool(s[field]) for s in runs), len(runs)
    lo, hi = wilson_pct(k, n)
    return f"{100 * k / n:.0f} ({lo:.0f}–{hi:.0f})"


def _entries(runs: list[dict[str, Any]]) -> dict[tuple[str, float, float], list[dict[str, Any]]]:
    """The runs by (algorithm, delay ms, noise m); keys rounded, so that 0.1 and 0.1000001 meet."""
    out: dict[tuple[str, float, float], list[dict[str, Any]]] = {}
    for s in runs:
        out.setdefault((s["algorithm"], round(s["delay_ms"], 6), round(s["noise_m"], 6)), []).append(s)
    return out


def noise_table(runs: list[dict[str, Any]], field: str) -> str:
    """One row per noise level, one column per algorithm and delay."""
    entries = _entries(runs)
    noises = sorted({k[2] for k in entries})
    head = ("σ m", *(f"{NAMES[a]}, {d:g} ms" for a, d in COLUMNS))
    rows = []
    for sigma in noises:
        cells = [entries.get((alg, delay, sigma)) for alg, delay in COLUMNS]
        rows.append([f"{sigma:g}", *(rate(c, field) if c else "—" for c in cells)])
    return table(head, rows)


def noise_fine_figure(out: Path) -> str:
    """The figure's Markdown from an experiment folder of noise_fine.toml."""
    rows = [json.loads(line) for line in (out / "results.jsonl").read_text().splitlines()]
    runs = [r["summary"] for r in rows if "summary" in r]
    if not runs:
        raise SystemExit(f"regen: {out / 'results.jsonl'} holds no finished run")
    sizes = [len(v) for v in _entries(runs).values()]
    maps = " and ".join(sorted({s["map"] for s in runs}))
    limit_s = read_toml(FILE)["defaults"]["time_limit_s"]
    per_entry = f"{min(sizes)}" if min(sizes) == max(sizes) else f"{min(sizes)}–{max(sizes)}"
    return (
        f"`telehaptic experiment config/experiments/noise_fine.toml`: {len(rows):,} runs "
        f"({len(rows) - len(runs)} failed). {maps} pooled ({per_entry} runs an entry), deadband "
        f"{runs[0]['deadband']}, time limit {limit_s:g} s; % of runs with the 95 % interval "
        "(Wilson's score) in brackets.\n\n"
        "Reached the goal:\n\n"
        + noise_table(runs, "reached_goal")
        + "\nEnded in a collision:\n\n"
        + noise_table(runs, "collided")
    )
