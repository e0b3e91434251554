"""`telehaptic run`'s sign of life, so that a session is not silent until its end: on a
terminal, one line redrawn once a second with the session's time, the
robot's state and distance to the goal, the round trip and the bytes per second the
relay forwards each way. Nothing when stderr is not a terminal (a log, a pipe, CI)."""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import TextIO

from telehaptic.chatter import SlaveProgress, read_progress


def wants_progress(stream: TextIO) -> bool:
    return stream.isatty() and os.environ.get("TERM") != "dumb"


def progress_line(now: SlaveProgress | None, m2s_bps: float | None, s2m_bps: float | None) -> str:
    if now is None:
        return "waiting for the roles to meet…"
    trip = "" if now.rtt_s is None else f"   round trip {now.rtt_s:.2f} s"
    wire = "" if m2s_bps is None or s2m_bps is None else f"   wire m2s {m2s_bps:.0f} B/s, s2m {s2m_bps:.0f} B/s"
    return f"t {now.t_s:5.0f} s   {now.state:<16} {now.to_goal_m:5.1f} m to the goal   {now.v_mps:.2f} m/s{trip}{wire}"


def _relay_bytes(netem_report: Path) -> tuple[int, int] | None:
    try:
        d = json.loads(netem_report.read_text())["directions"]
        return int(d["m2s"]["bytes_out"]), int(d["s2m"]["bytes_out"])
    except (OSError, ValueError, KeyError, TypeError):
        return None


class ProgressLine:
    """Redraws its line at most once every `every_s`, from the slave's progress file and
    the relay's report (both rewritten once a second by those processes). The wire's
    rates are the relay's counts between two of its reports."""

    def __init__(self, stream: TextIO, progress_file: Path, netem_report: Path, every_s: float = 1.0) -> None:
        self.stream, self.progress_file, self.netem_report, self.every_s = stream, progress_file, netem_report, every_s
        self._drawn_s: float | None = None
        self._seen: tuple[float, tuple[int, int]] | None = None  # when the counts last changed, and them
        self._rates: tuple[float | None, float | None] = (None, None)

    def poll(self, now_s: float) -> None:
        if self._drawn_s is not None and now_s - self._drawn_s < self.every_s:
            return
        self._drawn_s = now_s
        counted = _relay_bytes(self.netem_report)
        if counted is not None and (self._seen is None or counted != self._seen[1]):
            if self._seen is not None:
                then_s, before = self._seen
                dt = max(now_s - then_s, 1e-3)
                self._rates = ((counted[0] - before[0]) / dt, (counted[1] - before[1]) / dt)
            self._seen = (now_s, counted)
        self.stream.write("\r\x1b[K" + progress_line(read_progress(self.progress_file), *self._rates))
        self.stream.flush()

    def clear(self) -> None:
        """Leave the terminal as it was: the line is erased before the summary is printed."""
        if self._drawn_s is not None:
            self.stream.write("\r\x1b[K")
            self.stream.flush()
