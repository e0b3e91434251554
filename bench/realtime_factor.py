"""Real-time factor of simulated sessions: simulated seconds per wall second, on the
compiled perception and on its numpy reference side by side (slave/fast.py), and against
the commit before the compiled perception (BEFORE).

    .venv/bin/python -m bench.realtime_factor [--repeat N] [--grid]

A 30 s session (time limit 30 s) on map 2, seed 0, no delay, for PRF and
VFH+ at the thesis's rate (20 Hz) and at 1 kHz (perception every tick, and
every 50th tick = 20 Hz, as docs/design.md allows): its real-time factor, and the slave's
ticks per second (drivers.nodes.robot_tick: sensing, the node's tick, the robot's move).
Each perception runs in a child process of its own (`--one reference|compiled`: the choice
is made at import), the two interleaved repeat by repeat so that the machine's load falls
on both alike. The sessions at 20 Hz also run through the command line (`sim`, its second
run in a process, timed) on BEFORE's code, taken from git into a temporary directory and
run on this venv, interleaved with this commit's. `--grid` also times the thesis's grid
(`telehaptic experiment config/experiments/thesis.toml --jobs 2`, 900 runs, each commit's
own file) on each, in units of one `sim` process of map 2 with VFH+ from the shell. Prints
Markdown tables for BENCHMARKS.md; the median of N repeats (the grid once each).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

CASES = [  # (algorithm, rate_hz, perception_divider)
    ("prf", 20.0, 1),
    ("vfh", 20.0, 1),
    ("prf", 1000.0, 50),
    ("vfh", 1000.0, 50),
    ("prf", 1000.0, 1),
    ("vfh", 1000.0, 1),
]
MODES = ("reference", "compiled")
BEFORE = "5f9ad1d"  # the last commit before the compiled perception: the baseline of the A/B
BUILD_CODE = """
from setuptools import Extension, setup
from Cython.Build import cythonize
ext = Extension("_perception", ["_perception.pyx"], extra_compile_args=["-O2", "-ffp-contract=off"])
setup(ext_modules=cythonize([ext], quiet=True), script_args=["build_ext", "--inplace", "-q"])
"""
SESSION_CODE = """
import contextlib, io, json, sys, tempfile, time
from telehaptic.cli.main import main
with tempfile.TemporaryDirectory() as tmp:
    argv = [*sys.argv[1:], "--json", tmp + "/summary.json"]
    with contextlib.redirect_stdout(io.StringIO()):
        main(argv)  # the first run imports what the command needs
        t0 = time.perf_counter()
        main(argv)
        wall_s = time.perf_counter() - t0
    print(json.dumps({"wall_s": wall_s, "simulated_s": json.load(open(tmp + "/summary.json"))["time_s"]}))
"""


def one_pass() -> list[dict[str, float]]:
    """Every case once in this process: its simulated and wall seconds."""
    from telehaptic.configfile import load_config
    from telehaptic.drivers import sim as sim_driver
    from telehaptic.maps_io import load_map
    from telehaptic.session import SessionOptions

    spec = load_map("map2", load_config().robot.body_radius_m)
    untimed = sim_driver.robot_tick
    spent = [0.0, 0]

    def timed(*args: Any, **kwargs: Any) -> Any:  # the slave's tick, timed where the driver calls it
        t0 = time.perf_counter()
        try:
            return untimed(*args, **kwargs)
        finally:
            spent[0] += time.perf_counter() - t0
            spent[1] += 1

    sim_driver.robot_tick = timed
    out = []
    for algorithm, rate, divider in CASES:
        cfg = load_config(overrides=[f"session.perception_divider={divider}"])
        opts = SessionOptions(map="map2", algorithm=algorithm, rate_hz=rate, time_limit_s=30.0)
        spent[:] = [0.0, 0]
        t0 = time.perf_counter()
        summary = sim_driver.run_sim(opts, cfg, spec)
        wall = time.perf_counter() - t0
        out.append({"simulated_s": summary["time_s"], "wall_s": wall, "slave_ticks_per_s": spent[1] / spent[0]})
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
    rates: dict[str, list[list[float]]] = {mode: [[] for _ in CASES] for mode in MODES}
    simulated = [0.0] * len(CASES)
    for _ in range(repeat):
        for mode in MODES:
            for i, case in enumerate(_child(mode)):
                walls[mode][i].append(case["wall_s"])
                rates[mode][i].append(case["slave_ticks_per_s"])
                simulated[i] = case["simulated_s"]  # the same on both: tests/slave/test_fast.py
    lines = [
        "| algorithm | loop rate | perception | simulated s | wall s, reference | wall s, compiled "
        "| real-time factor, reference | real-time factor, compiled | speed-up "
        "| slave ticks/s, reference | slave ticks/s, compiled |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for i, (algorithm, rate, divider) in enumerate(CASES):
        ref, ours = (statistics.median(walls[mode][i]) for mode in MODES)
        ref_tps, our_tps = (statistics.median(rates[mode][i]) for mode in MODES)
        lines.append(
            f"| {algorithm} | {rate:g} Hz | {rate / divider:g} Hz | {simulated[i]:.2f} | {ref:.3f} | {ours:.3f} | "
            f"{simulated[i] / ref:.1f} | {simulated[i] / ours:.1f} | ×{ref / ours:.2f} | "
            f"{ref_tps:,.0f} | {our_tps:,.0f} |"
        )
    return (
        f"A 30 s session on map 2, seed 0, no delay, in one process, on the numpy reference "
        f"(`TELEHAPTIC_PERCEPTION=reference`) and the compiled perception; the median of {repeat} runs each:\n\n"
        + "\n".join(lines)
        + "\n"
    )


def before_env(into: Path, commit: str = BEFORE) -> dict[str, str]:
    """`commit`'s code, laid out as installed (a tree of links under `into`, its files in
    `into`/src) for this venv's Python, its compiled perception built when it has one: the
    environment that runs it. Its `telehaptic` is found before this checkout's (PYTHONPATH
    comes before the editable install's finder)."""
    from bench.grid import ROOT

    src, pkg = into / "src", into / "pkg" / "telehaptic"
    src.mkdir(parents=True)
    pkg.mkdir(parents=True)
    archive = subprocess.run(["git", "archive", commit], cwd=ROOT, capture_output=True, check=True).stdout
    subprocess.run(["tar", "-x", "-C", str(src)], input=archive, check=True)
    for entry in (src / "telehaptic").iterdir():
        (pkg / entry.name).symlink_to(entry)
    for folder in ("common", "master", "slave", "netem", "config"):  # pyproject.toml's package-dir
        (pkg / folder).symlink_to(src / folder)
    if (src / "slave" / "_perception.pyx").exists():  # its compiled perception, built as make builds it
        subprocess.run([sys.executable, "-c", BUILD_CODE], cwd=src / "slave", capture_output=True, check=True)
    return {**os.environ, "PYTHONPATH": str(into / "pkg")}


def _session(argv: list[str], env: dict[str, str], cwd: Path) -> dict[str, float]:
    cmd = [sys.executable, "-c", SESSION_CODE, *argv]
    done = subprocess.run(cmd, capture_output=True, text=True, env=env, cwd=cwd)
    if done.returncode != 0:
        raise RuntimeError(f"sim {' '.join(argv)}: {done.stderr.strip()[-300:]}")
    return json.loads(done.stdout)


def before_table(repeat: int = 3) -> str:
    """One session at 20 Hz through the command line on BEFORE, the reference and the
    compiled perception, interleaved: the median of `repeat` wall seconds each."""
    from bench.grid import ROOT

    with tempfile.TemporaryDirectory() as tmp:
        envs = {BEFORE: before_env(Path(tmp))} | {m: {**os.environ, "TELEHAPTIC_PERCEPTION": m} for m in MODES}
        walls: dict[tuple[str, str], list[float]] = {}
        simulated: dict[str, float] = {}
        for _ in range(repeat):
            for algorithm in ("prf", "vfh"):
                argv = ["sim", "--map", "map2", "--algorithm", algorithm, "--time-limit", "30"]
                for name, env in envs.items():
                    run = _session(argv, env, ROOT)
                    walls.setdefault((algorithm, name), []).append(run["wall_s"])
                    simulated[algorithm] = run["simulated_s"]
    lines = [
        f"| algorithm | simulated s | wall s, {BEFORE} | wall s, reference | wall s, compiled "
        f"| real-time factor, {BEFORE} | real-time factor, compiled | compiled against {BEFORE} |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for algorithm in ("prf", "vfh"):
        before, ref, ours = (statistics.median(walls[(algorithm, name)]) for name in (BEFORE, *MODES))
        sim_s = simulated[algorithm]
        lines.append(
            f"| {algorithm} | {sim_s:.2f} | {before:.3f} | {ref:.3f} | {ours:.3f} | {sim_s / before:.1f} "
            f"| {sim_s / ours:.1f} | ×{before / ours:.2f} |"
        )
    return (
        f"\nThe same sessions at 20 Hz through the command line (`telehaptic sim --map map2 --algorithm ALG "
        f"--time-limit 30`, the second run in a process), on commit {BEFORE} (the last before the compiled "
        f"perception) and on this commit, interleaved; the median of {repeat}:\n\n" + "\n".join(lines) + "\n"
    )


def grid_table() -> str:
    """The thesis's grid on BEFORE and on each perception, once, against one `sim` process on it."""
    from bench.grid import ROOT
    from bench.startup import wall_s

    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        envs = {BEFORE: before_env(Path(tmp))} | {m: {**os.environ, "TELEHAPTIC_PERCEPTION": m} for m in MODES}
        for name, env in envs.items():
            cwd = Path(tmp) / "src" if name == BEFORE else ROOT  # each commit's own grid file
            script = str(Path(sys.executable).with_name("telehaptic"))
            sim = [script, "sim", "--map", "map2", "--algorithm", "vfh"]
            one = statistics.median(wall_s(sim, env, cwd) for _ in range(3))
            with tempfile.TemporaryDirectory() as out:
                grid_argv = [script, "experiment", "config/experiments/thesis.toml", "--jobs", "2", "--out", out]
                grid = wall_s(grid_argv, env, cwd)
            rows.append((name, one, grid))
    lines = ["| code | one `sim`, s | the grid, s | the grid in `sim` processes |", "|---|---|---|---|"]
    names = {BEFORE: f"{BEFORE} (before)", "reference": "this commit, reference", "compiled": "this commit, compiled"}
    lines += [f"| {names[name]} | {one:.2f} | {grid:.0f} | {grid / one:.0f} |" for name, one, grid in rows]
    return (
        "\nThe thesis's grid, `telehaptic experiment config/experiments/thesis.toml --jobs 2` (900 runs and its "
        f"figures), against one `telehaptic sim --map map2 --algorithm vfh` (the median of 3), on commit {BEFORE} "
        f"and on this commit's two perceptions, one after another; the compiled grid is ×{rows[0][2] / rows[2][2]:.2f} "
        f"{BEFORE}'s and ×{rows[1][2] / rows[2][2]:.2f} the reference's:\n\n" + "\n".join(lines) + "\n"
    )


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--grid", action="store_true", help="also time the thesis's grid on each perception")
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
    print(before_table(args.repeat), end="")
    if args.grid:
        print(grid_table(), end="")
    return 0


if __name__ == "__main__":
    sys.exit(main())
