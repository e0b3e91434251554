"""The console a person drives from: the keys, or a gamepad's stick beside them."""

from __future__ import annotations

import sys
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from telehaptic.common.errors import ConfigError
from telehaptic.files import UsageError
from telehaptic.master.keys import InputTrack
from telehaptic.master.operators import HandInput
from telehaptic.person.keyboard import Console, read_track

PEOPLE = ("keyboard", "gamepad")  # operator.kind values a person at this terminal drives


def check_terminal(kind: str) -> None:
    """A person drives from a terminal: refused in one line, before anything starts, without one."""
    if kind in PEOPLE and not (sys.stdin.isatty() and sys.stdout.isatty()):
        raise ConfigError(f"--operator {kind} needs a terminal (stdin and stdout); over SSH use ssh -t")


def console_for(kind: str, deadman_s: float) -> Console:
    """operator.kind "keyboard": the terminal's keys (telehaptic.person.keyboard); "gamepad": the
    first gamepad SDL sees, with the keys still there (telehaptic.person.gamepad; one line, exit 2,
    when there is none)."""
    if kind == "gamepad":
        from telehaptic.person.gamepad import GamepadConsole, open_gamepad  # pygame: an optional dependency

        return GamepadConsole(deadman_s, open_gamepad())
    return Console(deadman_s)


@dataclass(frozen=True)
class InputFiles:
    """A person's input on file: where to write it at the end (--record-input), and a
    recording to drive with (--replay-input: --operator replay implied)."""

    record: str | None = None
    replay: str | None = None

    def operator(self, given: str | None) -> str | None:
        """The operator a command runs with: "replay" when a recording drives; any other one
        given with it is a mistake, said in one line."""
        if not self.replay:
            return given
        if given not in (None, "replay"):
            raise UsageError(f"--replay-input: the recorded person drives, not --operator {given}")
        return "replay"


def replay_of(kind: str, inputs: InputFiles) -> InputTrack | None:
    """The recorded person to replay (--replay-input), after the checks every command shares."""
    if kind == "replay" and not inputs.replay:
        raise UsageError("--operator replay: give the recording, --replay-input FILE")
    if inputs.record and kind == "autopilot":
        raise UsageError("--record-input: the autopilot has no input to record (--operator keyboard)")
    return read_track(inputs.replay) if inputs.replay else None


class Replayer:
    """A recorded person at the distributed master (`run`/`master --replay-input FILE`), in a
    console's place: tick k's input is the recording's. Once past its last change with the
    hand at rest, the person has let go for good: it quits, as after q (the robot stops
    first). On the wall clock, so a replay is the person's session again, not to the bit:
    for that, `sim --replay-input` on virtual time."""

    def __init__(self, track: InputTrack, rate_hz: float) -> None:
        self.track, self.rate_hz = track, rate_hz
        self.last_tick = track.changes[-1][0] if track.changes else 0
        self.quitting = False

    def __enter__(self) -> Replayer:
        return self

    def __exit__(self, *exc: object) -> None:
        pass

    def hand(self, now_s: float) -> HandInput:
        k = int(round(now_s * self.rate_hz))
        hand = self.track.at(k)
        if k >= self.last_tick and hand == HandInput():
            self.quitting = True
        return hand

    def show(self, view_of: Callable[[], Any], now_s: float) -> None:
        return None  # nobody watches a replay's panel: the recording and the summary say it
