"""Real-time factor of simulated sessions: simulated seconds per wall second.

    .venv/bin/python -m bench.realtime_factor [--repeat N]

A 30 s session (time limit 30 s) on map 2, seed 0, no delay, for PRF and
VFH+ at the thesis's rate (20 Hz) and at 1 kHz (perception every tick, and
every 50th tick = 20 Hz, as docs/design.md allows). Prints a Markdown table for
BENCHMARKS.md; the median of N repeats.
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import sys
import time

from telehaptic.configfile import load_config
from telehaptic.drivers.sim import run_sim
from telehaptic.maps_io import load_map
from telehaptic.session import SessionOptions

CASES = [  # (algorithm, rate_hz, perception_divider)
    ("prf", 20.0, 1),
    ("vfh", 20.0, 1),
    ("prf", 1000.0, 50),
    ("vfh", 1000.0, 50),
    ("prf", 1000.0, 1),
    ("vfh", 1000.0, 1),
]


def realtime_table(repeat: int = 3) -> str:
    """The Markdown table: each case's simulated and wall seconds, the median of `repeat`."""
    spec = load_map("map2", load_config().robot.body_radius_m)
    lines = [
        "| algorithm | loop rate | perception | simulated s | wall s (median) | real-time factor |",
        "|---|---|---|---|---|---|",
    ]
    for algorithm, rate, divider in CASES:
        cfg = load_config(overrides=[f"session.perception_divider={divider}"])
        opts = SessionOptions(map="map2", algorithm=algorithm, rate_hz=rate, time_limit_s=30.0)
        walls = []
        for _ in range(repeat):
            t0 = time.perf_counter()
            summary = run_sim(opts, cfg, spec)
            walls.append(time.perf_counter() - t0)
        wall = statistics.median(walls)
        lines.append(
            f"| {algorithm} | {rate:g} Hz | {rate / divider:g} Hz | {summary['time_s']:.2f} | "
            f"{wall:.3f} | {summary['time_s'] / wall:.1f} |"
        )
    return (
        f"A 30 s session on map 2, seed 0, no delay, in one process; the median of {repeat} runs:\n\n"
        + "\n".join(lines)
        + "\n"
    )


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    print(
        f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores, "
        f"Python {platform.python_version()}"
    )
    print(realtime_table(args.repeat), end="")
    return 0


if __name__ == "__main__":
    sys.exit(main())
