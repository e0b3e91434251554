"""The run summary of CONTRACT.md, built the same way for simulated and distributed sessions."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Callable

from telehaptic.common.config import Config
from telehaptic.common.wire import Message, encode
from telehaptic.common.metrics import stream_figures

from .session import SessionOptions, summary_fields

STREAMS = ("m2s_wave", "m2s_cmd", "s2m_wave", "s2m_guide")


def counted(send: Callable[[bytes], None], tel: Any, stream: str, t_ns: int) -> Callable[[bytes], None]:
    """`send`, also telling `tel` (a telemetry.Telemetry, or None) of each packet of
    `stream`: the sent events of the recording are the packets the tally counted."""
    if tel is None:
        return send
    return lambda data: (send(data), tel.sent(stream, t_ns, len(data)))


@dataclass
class StreamTally:
    """One stream's counts: values offered, values sent, message bytes sent."""

    samples: int = 0
    sent: int = 0
    bytes: int = 0

    def tick(self, msg: Message | None, send: Callable[[bytes], None], values: int = 1, coded: bool = True) -> None:
        """A tick's message (or None), encoded and handed to `send`. A coded stream
        (the waves) was offered a value this tick whether or not it sent one."""
        if coded:
            self.samples += values
        if msg is None:
            return
        if not coded:
            self.samples += values
        data = encode(msg)
        self.sent += values
        self.bytes += len(data)
        send(data)

    def as_tuple(self) -> tuple[int, int, int]:
        return self.samples, self.sent, self.bytes


def build_summary(cfg: Config, opts: SessionOptions, map_name: str, outcome: str,
                  time_s: float, path_length_m: float, min_clearance_m: float,
                  tallies: dict[str, tuple[int, int, int]], rejected: dict[str, int],
                  forward_min_j: float, backward_min_j: float, transparency_rmse_n: float,
                  collision: dict[str, Any] | None, stream_time_s: dict[str, float] | None = None,
                  **extra: Any) -> dict[str, Any]:
    """`tallies[stream]` = (values offered, values sent, message bytes sent); rates are per
    second of `stream_time_s[stream]` (the sending process's own duration), else of time_s."""
    stream_time_s = stream_time_s or {}
    summary = {
        **summary_fields(cfg, opts, map_name),
        "reached_goal": outcome == "reached_goal", "collided": outcome == "collided",
        "timed_out": outcome == "timed_out",
        "time_s": round(time_s, 6),
        "path_length_m": round(path_length_m, 4),
        "min_clearance_m": round(min_clearance_m, 4),
        "streams": {name: stream_figures(*tallies[name], stream_time_s.get(name, time_s), rejected.get(name, 0))
                    for name in STREAMS},
        "energy": {"forward_min_j": round(forward_min_j, 9), "backward_min_j": round(backward_min_j, 9)},
        "transparency_rmse_n": round(transparency_rmse_n, 6),
        "collision": collision,
    }
    summary.update(extra)
    return summary
