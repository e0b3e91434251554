"""A person at the keys: the terminal as the operator's console.

`Console` puts the terminal in cbreak mode (keys arrive as they are pressed, not
echoed; Ctrl-C still interrupts), reads what is waiting each tick without
blocking, and draws a panel a few times a second: the felt force F_m as a bar
against the full scale, speed, the automaton's state, the distance to the goal,
the link's round trip and the bytes per second on the wire. It needs a terminal
and nothing else: no display, so it works over SSH. What the keys mean, and the
dead-man rule, are master.keys's; the hand they drive is master.operators.Person.
"""

from __future__ import annotations

import json
import math
import os
import select
import signal
import sys
import termios
import time
import tty
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, TextIO

from telehaptic.common.automaton import State
from telehaptic.common.config import Config
from telehaptic.common.errors import ConfigError
from telehaptic.files import write_atomically
from telehaptic.master.keys import HeldKeys, InputTrack, parse_keys
from telehaptic.master.operators import HandInput

HELP = "keys: up/w faster  down/s back  left/a right/d turn  space stop  q quit (the robot stops first)"


@dataclass(frozen=True)
class PanelView:
    """What the panel shows this tick."""

    t_s: float
    force_m_n: float
    full_scale_n: float
    speed_mps: float
    state: str
    to_goal_m: float
    rtt_s: float | None
    m2s_bps: float
    s2m_bps: float
    hand: HandInput
    note: str = ""

    @classmethod
    def of(
        cls,
        cfg: Config,
        t_s: float,
        force_m_n: float,
        speed_mps: float,
        state: int | None,
        robot_xy: tuple[float, float] | None,
        goal_xy: tuple[float, float] | None,
        rtt_s: float | None,
        bytes_so_far: tuple[int, int],
        hand: HandInput | None,
        note: str = "",
    ) -> PanelView:
        """The panel of tick t_s from what the side that draws it knows: the robot where it is
        known to be (None: not yet), the frames' bytes so far (m2s, s2m) as rates."""
        per_s = 1.0 / t_s if t_s > 0 else 0.0
        to_goal = float("nan")
        if robot_xy is not None and goal_xy is not None:
            to_goal = math.hypot(goal_xy[0] - robot_xy[0], goal_xy[1] - robot_xy[1])
        return cls(
            t_s=t_s,
            force_m_n=force_m_n,
            full_scale_n=full_push_n(cfg),
            speed_mps=speed_mps,
            state=state_label(state),
            to_goal_m=to_goal,
            rtt_s=rtt_s,
            m2s_bps=bytes_so_far[0] * per_s,
            s2m_bps=bytes_so_far[1] * per_s,
            hand=hand if hand is not None else HandInput(),
            note=note,
        )


def full_push_n(cfg: Config) -> float:
    """The panel's full scale: the force k v_max that holds the wheel still under a full push."""
    return cfg.wheel.hand_gain_nspm * cfg.automaton.v_max_mps


def state_label(state: int | None) -> str:
    """The automaton's state as the panel names it ("at obstacle"); None: no guidance yet."""
    return "—" if state is None else State(state).name.lower().replace("_", " ")


def force_bar(force_n: float, full_scale_n: float, width: int = 40) -> str:
    """|F_m| against the full scale, as a bar of `width` cells (clipped at full scale)."""
    share = min(abs(force_n) / full_scale_n, 1.0) if full_scale_n > 0 else 0.0
    cells = round(share * width)
    return "[" + "#" * cells + "." * (width - cells) + "]"


def render_panel(view: PanelView) -> str:
    trip = "—" if view.rtt_s is None else f"{view.rtt_s:.2f} s"
    held = f"speed {view.hand.speed:+.0f}  turn {view.hand.turn:+.0f}"
    lines = [
        f"telehaptic — a person at the wheel      t {view.t_s:6.1f} s",
        "",
        f"felt force F_m {force_bar(view.force_m_n, view.full_scale_n)} {view.force_m_n:+5.2f} N"
        f" (full {view.full_scale_n:.2f} N)",
        f"speed          {view.speed_mps:+.2f} m/s      state  {view.state}",
        f"to the goal    {view.to_goal_m:5.1f} m        round trip {trip}",
        f"wire           m2s {view.m2s_bps:6.0f} B/s   s2m {view.s2m_bps:6.0f} B/s",
        f"held           {held}",
        "",
        HELP,
    ]
    if view.note:
        lines.append(view.note)
    return "\n".join(lines)


class Console:
    """The terminal, for the length of a session: `with Console(deadman_s) as console:`."""

    def __init__(
        self, deadman_s: float, panel_hz: float = 5.0, keys_in: TextIO | None = None, out: TextIO | None = None
    ):
        self.keys_in = keys_in or sys.stdin
        self.out = out or sys.stdout
        self.keys = HeldKeys(deadman_s)
        self.quitting = False
        self.panel_every_s = 1.0 / panel_hz
        self._drawn_s: float | None = None
        self._saved: list | None = None
        self._sigint: Any = signal.SIG_DFL

    def __enter__(self) -> Console:
        if not (self.keys_in.isatty() and self.out.isatty()):
            raise ConfigError("--operator keyboard needs a terminal (stdin and stdout); over SSH use ssh -t")
        fd = self.keys_in.fileno()
        self._saved = termios.tcgetattr(fd)
        tty.setcbreak(fd)
        # Ctrl-C is a quit like q: the robot is stopped first, not dropped mid-motion
        self._sigint = signal.signal(signal.SIGINT, lambda *_: setattr(self, "quitting", True))
        self.out.write("\x1b[?25l\x1b[2J")  # hide the cursor, clear the screen
        self.out.flush()
        return self

    def __exit__(self, *exc: object) -> None:
        if self._saved is not None:
            termios.tcsetattr(self.keys_in.fileno(), termios.TCSADRAIN, self._saved)
            signal.signal(signal.SIGINT, self._sigint)
        self.out.write("\x1b[?25h\n")
        self.out.flush()

    def hand(self, now_s: float) -> HandInput:
        """The keys waiting now, pressed into what is held; q (or Ctrl-C) starts the quitting."""
        fd = self.keys_in.fileno()
        data = b""
        while select.select([fd], [], [], 0)[0]:
            chunk = os.read(fd, 1024)
            if not chunk:
                break
            data += chunk
        for key in parse_keys(data):
            if key == "quit":
                self.quitting = True
            self.keys = self.keys.press(key, now_s)
        return HandInput() if self.quitting else self.keys.input(now_s)

    def show(self, view_of: Callable[[], PanelView], now_s: float) -> PanelView | None:
        """Draw the panel when it is due (a few times a second): `view_of` is called only
        then, not on every control tick. The view drawn, or None."""
        if self._drawn_s is not None and now_s - self._drawn_s < self.panel_every_s:
            return None
        self._drawn_s = now_s
        view = view_of()
        self.out.write("\x1b[H" + render_panel(view).replace("\n", "\x1b[K\n") + "\x1b[K\x1b[J")
        self.out.flush()
        return view


class WallPace:
    """Tick k starts at t0 + k dt on the wall clock (a simulated session a person drives)."""

    def __init__(self, rate_hz: float) -> None:
        self.dt_s = 1.0 / rate_hz
        self.t0 = time.monotonic()

    def wait(self, k: int) -> float:
        due = self.t0 + k * self.dt_s
        lag = due - time.monotonic()
        if lag > 0:
            time.sleep(lag)
        return time.monotonic() - self.t0


def write_track(path: str, track: InputTrack) -> None:
    """--record-input: one JSON object a line, {"tick", "speed", "turn"}, where the input changed."""

    lines = [json.dumps({"tick": k, "speed": s, "turn": t}) for k, s, t in track.changes]
    write_atomically(path, "".join(line + "\n" for line in lines))


def read_track(path: str) -> InputTrack:
    """--replay-input: what write_track wrote; a file that is not one is one line, exit 2."""
    try:
        text = open(path).read()
    except OSError as exc:
        raise ConfigError(f"--replay-input {path}: {exc.strerror}") from None
    changes: list[tuple[int, float, float]] = []
    for n, line in enumerate(text.splitlines(), 1):
        try:
            row = json.loads(line)
            k, speed, turn = int(row["tick"]), float(row["speed"]), float(row["turn"])
        except (ValueError, KeyError, TypeError):
            raise ConfigError(f"--replay-input {path}:{n}: not a recorded input line") from None
        if changes and k <= changes[-1][0] or not (-1 <= speed <= 1 and -1 <= turn <= 1):
            raise ConfigError(f"--replay-input {path}:{n}: ticks must rise and values lie in [-1, 1]")
        changes.append((k, speed, turn))
    return InputTrack(tuple(changes))
