"""How many UDP sessions with jitter start (issue 15 finding 12): N `telehaptic run`s in a
row over UDP, 200 ms and 30 ms of jitter, each one's outcome and how often its dialling
role opened its Zenoh session again.

  python bench/udp_start.py --runs 10 [--delay-ms 200] [--jitter-ms 30] [--loss 0.01]
                            [--set operator.heading=local ...]
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
from pathlib import Path


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=10)
    ap.add_argument("--delay-ms", type=float, default=200.0)
    ap.add_argument("--jitter-ms", type=float, default=30.0)
    ap.add_argument("--loss", type=float, default=0.0)
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="passed to run")
    ap.add_argument("--first-seed", type=int, default=31)
    args = ap.parse_args()
    started = 0
    with tempfile.TemporaryDirectory() as tmp:
        for seed in range(args.first_seed, args.first_seed + args.runs):
            out = Path(tmp) / f"{seed}.json"
            cmd = [sys.executable, "-m", "telehaptic", "run", "--transport", "udp", "--no-recording"]
            cmd += ["--delay-ms", str(args.delay_ms), "--jitter-ms", str(args.jitter_ms), "--seed", str(seed)]
            cmd += ["--loss", str(args.loss), *(x for kv in args.set for x in ("--set", kv))]
            cmd += ["--runs-dir", str(Path(tmp) / str(seed)), "--json", str(out)]
            r = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
            s = json.loads(out.read_text()) if out.exists() else {}
            goal = bool(s.get("reached_goal"))
            started += goal
            why = "" if goal else r.stderr.strip().splitlines()[-1] if r.stderr.strip() else ""
            head = f"seed {seed}: exit {r.returncode}, goal {goal}, time {s.get('time_s')} s"
            print(f"{head}, reopened {s.get('reopened')} {why}")
    print(f"{started} of {args.runs} reached the goal")
    return 0


if __name__ == "__main__":
    sys.exit(main())
