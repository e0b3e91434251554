"""How a recording is made and timed: one recording stream per sink (telemetry.handoff.Sinks)
behind one set of calls, the session clock as Rerun's time, and the
packet and byte rates binned on it."""

from __future__ import annotations

from typing import Any

import numpy as np
import rerun as rr

from telehaptic.telemetry.handoff import SIM_TIME, WALL_TIME

APP = "telehaptic"
RATE_BIN_NS = 1_000_000_000  # packet and byte rates over 1 s bins


def time_point(timeline: str, t_ns: int) -> dict:
    """`set_time` keywords for one instant of the session clock."""
    if timeline == SIM_TIME:
        return {"duration": np.timedelta64(int(t_ns), "ns")}
    return {"timestamp": np.datetime64(int(t_ns), "ns")}


def time_column(timeline: str, times_ns) -> rr.TimeColumn:
    """The session clock as a column, for `send_columns`."""
    t = np.asarray(times_ns, dtype=np.int64)
    if timeline == SIM_TIME:
        return rr.TimeColumn(SIM_TIME, duration=t.astype("timedelta64[ns]"))
    return rr.TimeColumn(WALL_TIME, timestamp=t.astype("datetime64[ns]"))


class RateBins:
    """Packets and bytes per second of one stream, over fixed bins of the session clock."""

    def __init__(self, width_ns: int = RATE_BIN_NS) -> None:
        self.width_ns = width_ns
        self.start_ns: int | None = None
        self.packets = 0
        self.bytes = 0

    def _close_until(self, t_ns: int, out: list) -> None:
        while self.start_ns is not None and t_ns >= self.start_ns + self.width_ns:
            end = self.start_ns + self.width_ns
            scale = 1e9 / self.width_ns
            out.append((end, self.packets * scale, self.bytes * scale))
            self.start_ns, self.packets, self.bytes = end, 0, 0

    def add(self, t_ns: int, nbytes: int, out: list) -> None:
        self.advance(t_ns, out)
        self.packets += 1
        self.bytes += nbytes

    def advance(self, t_ns: int, out: list) -> None:
        """Close every bin that ended by t_ns into `out` as (end_ns, packets/s, bytes/s)."""
        if self.start_ns is None:
            self.start_ns = t_ns
        self._close_until(t_ns, out)


class Fanout:
    """The same calls on one recording stream per sink (same recording id): a sink
    that fails (a viewer gone, a disk full) is dropped and reported once, and the
    others go on. A live sink (a viewer) is skipped while `lossless_only` is set: the
    writer that falls behind real time keeps the file whole and lets the live view drop."""

    def __init__(self, recording_id: str, named_sinks: list[tuple[str, Any, bool]], bp, report) -> None:
        self._report = report
        self._streams: list[tuple[str, rr.RecordingStream, bool]] = []
        self.lossless_only = False
        for name, sink, live in named_sinks:
            rec = rr.RecordingStream(APP, recording_id=recording_id)
            try:
                rec.set_sinks(sink, default_blueprint=bp)
                self._streams.append((name, rec, live))
            except Exception as exc:  # noqa: BLE001 - a sink that cannot open is reported; the others go on
                report(name, exc)

    def alive(self) -> bool:
        return bool(self._streams)

    def has(self, name: str) -> bool:
        return any(n == name for n, _, _ in self._streams)

    def has_live(self) -> bool:
        return any(live for _, _, live in self._streams)

    def __getattr__(self, method: str):
        def call(*args, **kwargs) -> None:
            for entry in list(self._streams):
                if entry[2] and self.lossless_only:
                    continue
                try:
                    getattr(entry[1], method)(*args, **kwargs)
                except Exception as exc:  # noqa: BLE001 - this sink is dropped, once
                    self._streams.remove(entry)
                    self._report(entry[0], exc)

        return call
