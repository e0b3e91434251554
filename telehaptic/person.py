"""The console a person drives from: the keys, or a gamepad's stick beside them (issue 18)."""

from __future__ import annotations

import sys

from telehaptic.common.errors import ConfigError

from .keyboard import Console

PEOPLE = ("keyboard", "gamepad")  # operator.kind values a person at this terminal drives


def check_terminal(kind: str) -> None:
    """A person drives from a terminal: refused in one line, before anything starts, without one."""
    if kind in PEOPLE and not (sys.stdin.isatty() and sys.stdout.isatty()):
        raise ConfigError(f"--operator {kind} needs a terminal (stdin and stdout); over SSH use ssh -t")


def console_for(kind: str, deadman_s: float) -> Console:
    """operator.kind "keyboard": the terminal's keys (telehaptic.keyboard); "gamepad": the
    first gamepad SDL sees, with the keys still there (telehaptic.gamepad; one line, exit 2,
    when there is none)."""
    if kind == "gamepad":
        from .gamepad import GamepadConsole, open_gamepad

        return GamepadConsole(deadman_s, open_gamepad())
    return Console(deadman_s)
