"""How many UDP sessions with jitter start: N `telehaptic run`s over
UDP (paired: QUIC; `--insecure`: plain UDP), 200 ms and 30 ms of jitter, each one's
outcome and when the robot had its first command; one at a time, or
`--at-once K` side by side (a loaded machine, as tests/system/test_delay.py runs three).

  python -m bench.udp_start --runs 10 [--delay-ms 200] [--jitter-ms 30] [--loss 0.01]
                            [--at-once 3] [--keep DIR] [--insecure] [--set operator.heading=local ...]

`--keep DIR` keeps each run's folder (its roles' and relay's logs) there.
"""

from __future__ import annotations

import argparse
import json
import re
import subprocess
import sys
import tempfile
from pathlib import Path


def _command(args: argparse.Namespace, seed: int, folder: Path) -> list[str]:
    cmd = [sys.executable, "-m", "telehaptic", "run", "--transport", "udp", "--no-recording"]
    cmd += ["--delay-ms", str(args.delay_ms), "--jitter-ms", str(args.jitter_ms), "--seed", str(seed)]
    cmd += ["--loss", str(args.loss), *(x for kv in args.set for x in ("--set", kv))]
    cmd += ["--insecure"] if args.insecure else []
    return cmd + ["--runs-dir", str(folder / str(seed)), "--json", str(folder / f"{seed}.json")]


def _first_command_s(seed: int, folder: Path) -> float | None:
    """Seconds from the slave's loop start to the sending of the first master command it
    took (the start's length as the robot sees it, less the one-way delay), from the slave's
    report in the run folder."""
    for report in (folder / str(seed)).glob("2*/slave.json"):
        rep = json.loads(report.read_text())
        if rep.get("first_cmd_sent_ns") and rep.get("t0_ns"):
            return (rep["first_cmd_sent_ns"] - rep["t0_ns"]) / 1e9
    return None


def _why(err: str, runs: Path) -> str:
    """What a session that missed its goal said last: each role's last log line (the run's
    own line names only the role that ended first), without the run's temporary paths."""
    lines = [
        f"{log.stem}: {log.read_text(errors='replace').strip().splitlines()[-1]}"
        for log in sorted(runs.glob("2*/[ms][al]*.log"))
        if log.read_text(errors="replace").strip()
    ]
    said = "; ".join(lines) or (err.strip().splitlines()[-1] if err.strip() else "")
    return re.sub(r"/[^\s;)]+", "…", said.replace("telehaptic master: ", "").replace("telehaptic slave: ", ""))


def _outcome(seed: int, proc: subprocess.Popen, folder: Path) -> dict:
    _, err = proc.communicate(timeout=400)
    out = folder / f"{seed}.json"
    s = json.loads(out.read_text()) if out.exists() else {}
    goal = bool(s.get("reached_goal"))
    why = "" if goal else _why(err, folder / str(seed))
    first = _first_command_s(seed, folder)
    return {
        "seed": seed,
        "exit": proc.returncode,
        "goal": goal,
        "time_s": s.get("time_s"),
        "first_s": first,
        "why": why,
    }


def udp_starts(args: argparse.Namespace) -> list[dict]:
    """Each run's outcome: exit status, goal, time, when the first command was sent, why not."""
    seeds = list(range(args.first_seed, args.first_seed + args.runs))
    out = []
    with tempfile.TemporaryDirectory() as tmp:
        folder = args.keep or Path(tmp)
        folder.mkdir(parents=True, exist_ok=True)
        for i in range(0, len(seeds), args.at_once):
            batch = seeds[i : i + args.at_once]
            procs = {
                s: subprocess.Popen(
                    _command(args, s, folder), stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True
                )
                for s in batch
            }
            out += [_outcome(s, p, folder) for s, p in procs.items()]
    return out


def parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=10)
    ap.add_argument("--delay-ms", type=float, default=200.0)
    ap.add_argument("--jitter-ms", type=float, default=30.0)
    ap.add_argument("--loss", type=float, default=0.0)
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="passed to run")
    ap.add_argument("--first-seed", type=int, default=31)
    ap.add_argument("--at-once", type=int, default=1, metavar="K", help="sessions side by side")
    ap.add_argument("--keep", type=Path, default=None, metavar="DIR", help="keep the runs' folders here")
    ap.add_argument("--insecure", action="store_true", help="plain UDP, not QUIC (run's --insecure)")
    return ap


def udp_table() -> str:
    """48 UDP sessions at 1 s one way, 30 ms of jitter and 1 % loss, three at a time: paired,
    QUIC: how often a session starts over a slow, lossy link, and what a start that fails says."""
    args = parser().parse_args(["--runs", "48", "--delay-ms", "1000", "--loss", "0.01", "--at-once", "3"])
    args.first_seed = 61
    runs = udp_starts(args)
    goals = [r for r in runs if r["goal"]]
    started = [r for r in runs if r["first_s"] is not None]
    firsts = sorted(r["first_s"] for r in started)
    rows = [
        "| sessions | started (a command taken) | reached the goal | ended exit 1 with a line saying why "
        "| first command sent, median / slowest |",
        "|---|---|---|---|---|",
        f"| {len(runs)} | {len(started)} | {len(goals)} | {sum(r['exit'] == 1 for r in runs)} "
        f"| {firsts[len(firsts) // 2]:.1f} s / {firsts[-1]:.1f} s |"
        if firsts
        else f"| {len(runs)} | 0 | 0 | — | — |",
    ]
    whys = sorted({r["why"] for r in runs if not r["goal"]})
    said = "".join(f"- {w or '(no line)'}\n" for w in whys)
    return (
        f"`telehaptic run --transport udp --delay-ms 1000 --jitter-ms 30 --loss 0.01` (paired: QUIC), seeds "
        f"{args.first_seed}-{args.first_seed + args.runs - 1}, three at once on this machine (the relay reorders "
        "datagrams with the jitter):\n\n"
        + "\n".join(rows)
        + "\n"
        + (f"\nWhat the sessions that did not reach the goal said last:\n\n{said}" if said else "")
    )


def main() -> int:
    args = parser().parse_args()
    runs = udp_starts(args)
    for r in runs:
        first = "none" if r["first_s"] is None else f"{r['first_s']:.1f} s"
        print(f"seed {r['seed']}: exit {r['exit']}, goal {r['goal']}, time {r['time_s']} s, first command {first}")
        if r["why"]:
            print(f"  {r['why']}")
    print(f"{sum(r['goal'] for r in runs)} of {args.runs} reached the goal ({args.at_once} at once)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
