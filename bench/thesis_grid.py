"""Wall time of the whole thesis grid (900 runs) with --jobs 2.

    .venv/bin/python bench/thesis_grid.py [--out DIR] [--jobs 2]

Runs `telehaptic experiment config/experiments/thesis.toml` into a fresh
folder and prints the wall time of the runs and of the whole command
(report and figures included). Target (issue 4): under 5 minutes.
"""

from __future__ import annotations

import argparse
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--out", help="keep the results here (default: a temporary folder)")
    ap.add_argument("--jobs", type=int, default=2)
    args = ap.parse_args()
    out = Path(args.out) if args.out else Path(tempfile.mkdtemp(prefix="thesis-grid-"))
    if out.exists():
        shutil.rmtree(out)
    exe = Path(sys.executable).with_name("telehaptic")
    root = Path(__file__).resolve().parent.parent
    t0 = time.monotonic()
    r = subprocess.run(
        [
            str(exe),
            "experiment",
            str(root / "config/experiments/thesis.toml"),
            "--jobs",
            str(args.jobs),
            "--out",
            str(out),
        ],
        capture_output=True,
        text=True,
    )
    total = time.monotonic() - t0
    if r.returncode != 0:
        print(r.stderr, file=sys.stderr)
        return r.returncode
    found = re.search(r"in ([\d.]+) s:", r.stdout)
    if found is None:
        print(f"no run time in the output: {r.stdout}", file=sys.stderr)
        return 1
    runs_s = float(found.group(1))
    print(f"machine: {os.cpu_count()} cores; --jobs {args.jobs}")
    print(f"900 runs: {runs_s:.1f} s; whole command with report and figures: {total:.1f} s; results in {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
