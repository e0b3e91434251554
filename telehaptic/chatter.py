"""What a role says while it runs: one line when it listens or dials, when the peer is there, when the
peer's frames are first accepted, and when the session ends and why; with -v a line a
second of its state; with -q warnings only. Lines go to stderr (the role's log under
`run`) as `telehaptic <role>: ...`, through the standard `logging` module."""

from __future__ import annotations

import json
import logging
import math
import sys
from collections.abc import Callable
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from telehaptic.common.roles import PEER_OF

if TYPE_CHECKING:  # types only: every process imports this module (`--help` too), most never an inbox
    from telehaptic.common.automaton import State  # and numpy with it
    from telehaptic.common.inbox import FrameInbox
    from telehaptic.common.kinematics import Pose

LOG = logging.getLogger("telehaptic.role")  # a role's own lines, "telehaptic <role>: ..."
SAY = logging.getLogger("telehaptic")  # every other command's notices, each line as written


class _Stderr(logging.StreamHandler):
    """To whatever sys.stderr is when a line is said (a test's capture, a redirected stream)."""

    def emit(self, record: logging.LogRecord) -> None:
        self.stream = sys.stderr
        super().emit(record)


def setup_cli() -> None:
    """Notices and errors go to stderr through `logging`, results
    to stdout; each message carries its own "telehaptic <command>: " prefix."""
    if not any(isinstance(h, _Stderr) for h in SAY.handlers):
        handler = _Stderr()
        handler.setFormatter(logging.Formatter("%(message)s"))
        SAY.addHandler(handler)
    SAY.setLevel(logging.INFO)
    SAY.propagate = False


setup_cli()  # whoever imports telehaptic's code (a test, a bench) hears its notices too


def setup(role: str, verbosity: int) -> None:
    """-q (verbosity -1): warnings only; none (0): what happens; -v (1): and a line a second."""
    handler = _Stderr()
    handler.setFormatter(logging.Formatter(f"telehaptic {role}: %(message)s"))
    LOG.handlers[:] = [handler]
    LOG.propagate = False
    LOG.setLevel({-1: logging.WARNING, 0: logging.INFO}.get(verbosity, logging.DEBUG))


@dataclass(frozen=True)
class SlaveProgress:
    """The robot's state once a second: -v's line, and the progress file `run` shows."""

    t_s: float
    state: str
    to_goal_m: float
    v_mps: float
    rtt_s: float | None

    def __str__(self) -> str:
        trip = "" if self.rtt_s is None else f" (round trip {self.rtt_s:.2f} s)"
        return f"{self.state}, {self.to_goal_m:.1f} m to the goal, {self.v_mps:.2f} m/s{trip}"


class Chatter:
    """The per-tick part: the first accepted frame of the peer, -v's status line, and
    (slave, under `run`) the progress file rewritten once a second."""

    def __init__(self, role: str, rate_hz: float, progress_file: str | None = None) -> None:
        self.role, self.every = role, max(1, round(rate_hz))
        self.heard = False
        self.progress_file = None if progress_file is None else Path(progress_file)

    def tick(self, k: int, inbox: FrameInbox, status: Callable[[float], object]) -> None:
        """`status(t_s)` is called only when its line is due (once a second, and only with -v
        or a progress file): not on every tick."""
        if not self.heard and inbox.accepted > 0:
            self.heard = True
            LOG.info(f"the {PEER_OF[self.role]}'s frames arrive; the session runs{_round_trip(inbox)}")
        if k % self.every != 0:
            return
        debug = LOG.isEnabledFor(logging.DEBUG)
        if not debug and self.progress_file is None:
            return
        now = status(k / self.every)
        if debug:
            LOG.debug(f"t {k / self.every:.0f} s: {now}, frames {inbox.accepted} in, {inbox.rejected} refused")
        if self.progress_file is not None and isinstance(now, SlaveProgress):
            write_progress(self.progress_file, now)


def write_progress(path: Path, now: SlaveProgress) -> None:
    """One JSON line, replaced whole (a reader never sees half of it); a failure to write
    it costs the display only, never the session."""
    tmp = path.with_name(f".{path.name}.tmp")
    try:
        tmp.write_text(json.dumps(asdict(now)) + "\n")
        tmp.replace(path)
    except OSError:
        pass


def read_progress(path: Path) -> SlaveProgress | None:
    try:
        return SlaveProgress(**json.loads(path.read_text()))
    except (OSError, ValueError, TypeError):
        return None


def slave_status(
    t_s: float, state: State, pose: Pose, goal: tuple[float, float, float], v_mps: float, inbox: FrameInbox
) -> SlaveProgress:
    to_goal = math.hypot(goal[0] - pose.x_m, goal[1] - pose.y_m)
    name = state.name.lower().replace("_", " ")
    return SlaveProgress(t_s, name, to_goal, v_mps, rtt_s(inbox))


def master_status(force_n: float, inbox: FrameInbox) -> str:
    return f"felt force {force_n:.2f} N{_round_trip(inbox)}"


def rtt_s(inbox: FrameInbox) -> float | None:
    """The round trip the echoes measured (common/clock.py), or None before the first."""
    clock = inbox.clock()
    return None if clock is None else clock.best.rtt_ns / 1e9


def _round_trip(inbox: FrameInbox) -> str:
    rtt = rtt_s(inbox)
    return "" if rtt is None else f" (round trip {rtt:.2f} s)"
