"""What a role says while it runs (issue 17 finding 1: `telehaptic slave` and `master`
printed nothing): one line when it listens or dials, when the peer is there, when the
peer's frames are first accepted, and when the session ends and why; with -v a line a
second of its state; with -q warnings only. Lines go to stderr (the role's log under
`run`) as `telehaptic <role>: ...`, through the standard `logging` module."""

from __future__ import annotations

import logging
import math
import sys
from collections.abc import Callable
from typing import Any

from telehaptic.common.automaton import State

LOG = logging.getLogger("telehaptic.role")
PEER_OF = {"slave": "master", "master": "slave"}


def setup(role: str, verbosity: int) -> None:
    """-q (verbosity -1): warnings only; none (0): what happens; -v (1): and a line a second."""
    handler = logging.StreamHandler(sys.stderr)
    handler.setFormatter(logging.Formatter(f"telehaptic {role}: %(message)s"))
    LOG.handlers[:] = [handler]
    LOG.propagate = False
    LOG.setLevel({-1: logging.WARNING, 0: logging.INFO}.get(verbosity, logging.DEBUG))


class Chatter:
    """The per-tick part: the first accepted frame of the peer, and -v's status line."""

    def __init__(self, role: str, rate_hz: float) -> None:
        self.role, self.every = role, max(1, round(rate_hz))
        self.heard = False

    def tick(self, k: int, inbox: Any, status: Callable[[], str]) -> None:
        """`status` is called only when its line is due (-v, once a second): not on every tick."""
        if not self.heard and inbox.accepted > 0:
            self.heard = True
            LOG.info(f"the {PEER_OF[self.role]}'s frames arrive; the session runs{_round_trip(inbox)}")
        if k % self.every == 0 and LOG.isEnabledFor(logging.DEBUG):
            LOG.debug(f"t {k / self.every:.0f} s: {status()}, frames {inbox.accepted} in, {inbox.rejected} refused")


def slave_status(state: int, pose: Any, goal: tuple[float, float, float], v_mps: float, inbox: Any) -> str:
    to_goal = math.hypot(goal[0] - pose.x_m, goal[1] - pose.y_m)
    name = State(state).name.lower().replace("_", " ")
    return f"{name}, {to_goal:.1f} m to the goal, {v_mps:.2f} m/s{_round_trip(inbox)}"


def master_status(force_n: float, inbox: Any) -> str:
    return f"felt force {force_n:.2f} N{_round_trip(inbox)}"


def rtt_s(inbox: Any) -> float | None:
    """The round trip the echoes measured (common/clock.py), or None before the first."""
    clock = inbox.clock()
    return None if clock is None else clock.best.rtt_ns / 1e9


def _round_trip(inbox: Any) -> str:
    rtt = rtt_s(inbox)
    return "" if rtt is None else f" (round trip {rtt:.2f} s)"
