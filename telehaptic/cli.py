"""The `telehaptic` command line (CONTRACT.md "CLI")."""

from __future__ import annotations

import argparse
import sys

from telehaptic.common.errors import TelehapticError


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="telehaptic",
        description="Shared-control haptic teleoperation over a delayed network.")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True
    for name, text in [
        ("sim", "a simulated session (one process, virtual time)"),
        ("run", "a distributed session on loopback (slave, netem relay, master)"),
        ("slave", "the robot-side role alone"),
        ("master", "the operator-side role alone"),
        ("netem", "the delay/jitter/loss relay alone"),
        ("experiment", "a grid of simulated sessions"),
        ("config", "print the merged configuration"),
    ]:
        sub.add_parser(name, help=text)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        print(f"telehaptic {args.command}: not yet available", file=sys.stderr)
        return 1
    except TelehapticError as exc:
        print(f"telehaptic: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
