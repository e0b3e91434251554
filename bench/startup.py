"""Start-up: how long a command takes from the shell to its exit, against the imports it
cannot do without (docs/design.md "Start-up").

    .venv/bin/python -m bench.startup [--repeat N]

Each command is a fresh process, as a user's shell starts it (the installed `telehaptic`
script beside this interpreter); the commands are interleaved repeat by repeat so that the
machine's load falls on all alike. The commands that simulate nothing are measured against
`python -c 'import numpy'`, a short `sim` against `python -c 'import numpy, pymunk'`.
Prints a Markdown table for BENCHMARKS.md; the median of N (7) repeats.
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

NUMPY = ("python -c 'import numpy'", [sys.executable, "-c", "import numpy"])
NUMPY_PYMUNK = ("python -c 'import numpy, pymunk'", [sys.executable, "-c", "import numpy, pymunk"])


def _commands(tmp: Path) -> list[tuple[str, list[str], str | None]]:
    """(what a user types, argv, the baseline it is measured against)."""
    script = str(Path(sys.executable).with_name("telehaptic"))
    short_sim = ["sim", "--time-limit", "0.05", "--json", str(tmp / "s.json")]
    return [
        (NUMPY[0], NUMPY[1], None),
        (NUMPY_PYMUNK[0], NUMPY_PYMUNK[1], None),
        ("telehaptic --help", [script, "--help"], NUMPY[0]),
        ("telehaptic --version", [script, "--version"], NUMPY[0]),
        ("telehaptic config", [script, "config"], NUMPY[0]),
        ("telehaptic sim --time-limit 0.05", [script, *short_sim], NUMPY_PYMUNK[0]),
    ]


def wall_s(argv: list[str], env: dict[str, str] | None = None, cwd: Path | None = None) -> float:
    """Wall seconds of one command, as a fresh process; RuntimeError when it fails."""
    t0 = time.perf_counter()
    done = subprocess.run(argv, capture_output=True, text=True, env=env, cwd=cwd)
    wall = time.perf_counter() - t0
    if done.returncode != 0:
        raise RuntimeError(f"{' '.join(argv)}: exit {done.returncode}: {done.stderr.strip()[-300:]}")
    return wall


def startup_table(repeat: int = 7) -> str:
    with tempfile.TemporaryDirectory() as tmp:
        commands = _commands(Path(tmp))
        walls: dict[str, list[float]] = {name: [] for name, _, _ in commands}
        for _ in range(repeat):
            for name, argv, _ in commands:
                walls[name].append(wall_s(argv))
    medians = {name: statistics.median(w) for name, w in walls.items()}
    lines = ["| command | median s | against | ratio |", "|---|---|---|---|"]
    for name, _, base in commands:
        against = "—" if base is None else f"`{base}`"
        ratio = "—" if base is None else f"×{medians[name] / medians[base]:.2f}"
        lines.append(f"| `{name}` | {medians[name]:.3f} | {against} | {ratio} |")
    return (
        f"Each command a fresh process, interleaved, the median of {repeat}; the commands that simulate "
        "nothing against numpy's import, a 0.05 s `sim` against numpy's and pymunk's:\n\n" + "\n".join(lines) + "\n"
    )


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=7)
    print(startup_table(ap.parse_args().repeat), end="")
    return 0


if __name__ == "__main__":
    sys.exit(main())
