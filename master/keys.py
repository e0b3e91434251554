"""A person's keys, as the operator reads them: bytes from a terminal -> key names ->
what is held. Pure: the terminal itself is read at the edge
(telehaptic/person/keyboard.py), the time is passed in.

A terminal reports presses, never releases: a held key arrives once, then again
and again at the terminal's repeat rate (after ~0.25-0.5 s, then every ~30-40 ms).
So a key counts as held while its presses keep coming, and the dead-man rule is
that of every teleoperation console: no key for `deadman_s` and the hand lets go
(all zero): the master's command says so and the slave stops the robot on its side
(protocol 7, master/node.py), the wheel comes to rest; the slave's own watchdog stays
the second line.
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass

from .operators import HandInput

# byte sequences -> names: arrows as VT100/xterm send them (normal and application mode)
SEQUENCES = {
    b"\x1b[A": "up",
    b"\x1b[B": "down",
    b"\x1b[C": "right",
    b"\x1b[D": "left",
    b"\x1bOA": "up",
    b"\x1bOB": "down",
    b"\x1bOC": "right",
    b"\x1bOD": "left",
}
LETTERS = {"w": "up", "s": "down", "a": "left", "d": "right", " ": "stop", "q": "quit", "\x03": "quit"}
AXES = {"up": ("speed", 1.0), "down": ("speed", -1.0), "left": ("turn", 1.0), "right": ("turn", -1.0)}


def parse_keys(data: bytes) -> list[str]:
    """The key names in what a terminal sent; anything else is skipped."""
    keys, i = [], 0
    while i < len(data):
        seq = data[i : i + 3]
        if seq in SEQUENCES:
            keys.append(SEQUENCES[seq])
            i += 3
            continue
        name = LETTERS.get(chr(data[i]).lower())
        if name is not None:
            keys.append(name)
        i += 1
    return keys


@dataclass(frozen=True)
class HeldKeys:
    """Per axis, the direction last pressed and when. Pressing the opposite key turns
    the axis round; space lets go of both at once."""

    deadman_s: float
    speed: float = 0.0
    turn: float = 0.0
    speed_at_s: float | None = None
    turn_at_s: float | None = None

    def press(self, key: str, now_s: float) -> HeldKeys:
        if key == "stop":
            return HeldKeys(self.deadman_s)
        if key not in AXES:
            return self
        axis, sign = AXES[key]
        if axis == "speed":
            return HeldKeys(self.deadman_s, sign, self.turn, now_s, self.turn_at_s)
        return HeldKeys(self.deadman_s, self.speed, sign, self.speed_at_s, now_s)

    def input(self, now_s: float) -> HandInput:
        """What is held at `now_s`: an axis whose key has not come again within the
        dead-man time is let go."""
        return HandInput(self._held(self.speed, self.speed_at_s, now_s), self._held(self.turn, self.turn_at_s, now_s))

    def _held(self, value: float, at_s: float | None, now_s: float) -> float:
        return value if at_s is not None and now_s - at_s < self.deadman_s else 0.0


@dataclass(frozen=True)
class InputTrack:
    """A person's input, tick by tick, as recorded (--record-input) and replayed
    (--replay-input): (tick, speed, turn) where it changed, each held until the next.
    Replayed through the same Person on the same map and seed, a simulated session
    runs again exactly as the person drove it."""

    changes: tuple[tuple[int, float, float], ...] = ()

    def at(self, tick: int) -> HandInput:
        i = bisect.bisect_right(self.changes, (tick, math.inf, math.inf))  # the last change at or before tick
        return HandInput(*self.changes[i - 1][1:]) if i else HandInput()

    def then(self, tick: int, hand: HandInput) -> InputTrack:
        """This track with tick's input added, when it differs from what is held."""
        last = HandInput(*self.changes[-1][1:]) if self.changes else HandInput()
        if last == hand:
            return self
        return InputTrack((*self.changes, (tick, hand.speed, hand.turn)))


def stick_input(x: float, y: float, deadzone: float) -> HandInput:
    """A gamepad's left stick -> what the hand does: up is forward (SDL's y grows
    downwards), left is a left turn; inside the deadzone (a resting stick's drift) it
    is zero, beyond it rescaled so that the edge of the deadzone is 0 and full tilt 1.
    A spring-centred stick is its own dead-man: let go, it returns to rest."""

    def axis(v: float) -> float:
        v = max(-1.0, min(1.0, v))
        if abs(v) <= deadzone:
            return 0.0
        return (abs(v) - deadzone) / (1.0 - deadzone) * (1.0 if v > 0 else -1.0)

    return HandInput(-axis(y), -axis(x))


def rumble_strength(force_n: float, full_scale_n: float) -> float:
    """The felt force F_m as a rumble strength in [0, 1] (against the panel's full scale)."""
    return min(abs(force_n) / full_scale_n, 1.0) if full_scale_n > 0 else 0.0
