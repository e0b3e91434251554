"""The table of an experiment of config/experiments/delay.toml: for each way of
closing the heading loop (the set), delay and deadband, over maps 1-3 x PRF/VFH+ x 5
seeds: runs that reached the goal, collisions, channel energy below 0, and the mean
time to goal and path length against the same cell's 0 ms run.

    telehaptic experiment config/experiments/delay.toml --jobs 2 --out runs/delay
    python -m bench.delay_table runs/delay/results.csv
"""

from __future__ import annotations

import csv
import sys
from collections import defaultdict


def delay_table(path: str) -> str:
    """The Markdown table of an experiment's results.csv."""
    with open(path, newline="") as fh:
        rows = list(csv.DictReader(fh))
    cells: dict[tuple[str, str, float], list[dict]] = defaultdict(list)
    for r in rows:
        cells[(r["set"], r["deadband"], float(r["delay_ms"]))].append(r)
    out = [
        "| heading | deadband | delay ms | goal | collided | energy < 0 | time s (x 0 ms) | worst cell | path m |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for (name, band, delay), runs in sorted(cells.items()):
        base = cells[(name, band, 0.0)]
        goal = sum(r["reached_goal"] == "True" for r in runs)
        hit = sum(r["collided"] == "True" for r in runs)
        negative = sum(min(float(r["forward_min_j"]), float(r["backward_min_j"])) < 0 for r in runs)
        t = _mean(runs, "time_s")
        ratios = [_mean(_of(runs, m, a), "time_s") / _mean(_of(base, m, a), "time_s") for m, a in _pairs(runs)]
        out.append(
            f"| {name} | {band} | {delay:g} | {goal}/{len(runs)} | {hit} | {negative} | "
            f"{t:.1f} ({t / _mean(base, 'time_s'):.2f}) | {max(ratios):.2f} | {_mean(runs, 'path_length_m'):.1f} |"
        )
    return "\n".join(out) + "\n"


def _pairs(runs: list[dict]) -> list[tuple[str, str]]:
    return sorted({(r["map"], r["algorithm"]) for r in runs})


def _of(runs: list[dict], map_name: str, algorithm: str) -> list[dict]:
    return [r for r in runs if r["map"] == map_name and r["algorithm"] == algorithm]


def _mean(runs: list[dict], key: str) -> float:
    return sum(float(r[key]) for r in runs) / len(runs)


if __name__ == "__main__":
    print(delay_table(sys.argv[1] if len(sys.argv) > 1 else "runs/delay/results.csv"), end="")
