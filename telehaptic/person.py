"""The console a person drives from: the keys, or a gamepad's stick beside them (issue 18)."""

from __future__ import annotations

from .keyboard import Console


def console_for(kind: str, deadman_s: float) -> Console:
    """operator.kind "keyboard": the terminal's keys (telehaptic.keyboard); "gamepad": the
    first gamepad SDL sees, with the keys still there (telehaptic.gamepad; one line, exit 2,
    when there is none)."""
    if kind == "gamepad":
        from .gamepad import GamepadConsole, open_gamepad

        return GamepadConsole(deadman_s, open_gamepad())
    return Console(deadman_s)
