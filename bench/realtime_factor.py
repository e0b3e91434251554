"""Real-time factor of simulated sessions: simulated seconds per wall second, on the
compiled perception and on its numpy reference side by side (slave/fast.py).

    .venv/bin/python -m bench.realtime_factor [--repeat N]

A 30 s session (time limit 30 s) on map 2, seed 0, no delay, for PRF and
VFH+ at the thesis's rate (20 Hz) and at 1 kHz (perception every tick, and
every 50th tick = 20 Hz, as docs/design.md allows). Each perception runs in a child
process of its own (`--one reference|compiled`: the choice is made at import), the two
interleaved repeat by repeat so that the machine's load falls on both alike. Prints a
Markdown table for BENCHMARKS.md; the median of N repeats.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import subprocess
import sys
import time

CASES = [  # (algorithm, rate_hz, perception_divider)
    ("prf", 20.0, 1),
    ("vfh", 20.0, 1),
    ("prf", 1000.0, 50),
    ("vfh", 1000.0, 50),
    ("prf", 1000.0, 1),
    ("vfh", 1000.0, 1),
]
MODES = ("reference", "compiled")


def one_pass() -> list[dict[str, float]]:
    """Every case once in this process: its simulated and wall seconds."""
    from telehaptic.configfile import load_config
    from telehaptic.drivers.sim import run_sim
    from telehaptic.maps_io import load_map
    from telehaptic.session import SessionOptions

    spec = load_map("map2", load_config().robot.body_radius_m)
    out = []
    for algorithm, rate, divider in CASES:
        cfg = load_config(overrides=[f"session.perception_divider={divider}"])
        opts = SessionOptions(map="map2", algorithm=algorithm, rate_hz=rate, time_limit_s=30.0)
        t0 = time.perf_counter()
        summary = run_sim(opts, cfg, spec)
        out.append({"simulated_s": summary["time_s"], "wall_s": time.perf_counter() - t0})
    return out


def _child(mode: str) -> list[dict[str, float]]:
    env = {**os.environ, "TELEHAPTIC_PERCEPTION": mode}
    from bench.grid import ROOT

    cmd = [sys.executable, "-m", "bench.realtime_factor", "--one", mode]
    done = subprocess.run(cmd, capture_output=True, text=True, env=env, cwd=ROOT)
    if done.returncode != 0:
        raise RuntimeError(f"bench.realtime_factor --one {mode}: {done.stderr.strip()[-300:]}")
    return json.loads(done.stdout)


def realtime_table(repeat: int = 3) -> str:
    """The Markdown table: each case's simulated and wall seconds on each perception, the
    median of `repeat`."""
    walls: dict[str, list[list[float]]] = {mode: [[] for _ in CASES] for mode in MODES}
    simulated = [0.0] * len(CASES)
    for _ in range(repeat):
        for mode in MODES:
            for i, case in enumerate(_child(mode)):
                walls[mode][i].append(case["wall_s"])
                simulated[i] = case["simulated_s"]  # the same on both: tests/slave/test_fast.py
    lines = [
        "| algorithm | loop rate | perception | simulated s | wall s, reference | wall s, compiled "
        "| real-time factor, reference | real-time factor, compiled | speed-up |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for i, (algorithm, rate, divider) in enumerate(CASES):
        ref, ours = (statistics.median(walls[mode][i]) for mode in MODES)
        lines.append(
            f"| {algorithm} | {rate:g} Hz | {rate / divider:g} Hz | {simulated[i]:.2f} | {ref:.3f} | {ours:.3f} | "
            f"{simulated[i] / ref:.1f} | {simulated[i] / ours:.1f} | ×{ref / ours:.2f} |"
        )
    return (
        f"A 30 s session on map 2, seed 0, no delay, in one process, on the numpy reference "
        f"(`TELEHAPTIC_PERCEPTION=reference`) and the compiled perception; the median of {repeat} runs each:\n\n"
        + "\n".join(lines)
        + "\n"
    )


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--one", choices=MODES, help=argparse.SUPPRESS)  # a child: one pass, as JSON
    args = ap.parse_args()
    if args.one is not None:
        from telehaptic.slave import fast

        if (fast.KERNELS is None) != (args.one == "reference"):
            print(f"asked for the {args.one} perception, but: {fast.WHY_REFERENCE}", file=sys.stderr)
            return 1
        print(json.dumps(one_pass()))
        return 0
    print(
        f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores, "
        f"Python {platform.python_version()}"
    )
    print(realtime_table(args.repeat), end="")
    return 0


if __name__ == "__main__":
    sys.exit(main())
