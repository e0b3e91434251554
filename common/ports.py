"""Message ports of a node: the link it is given, one inbox and one outbox per direction.

A node (slave.node, master.node) receives and sends bytes only through a
`Link`; the driver decides what the link is (a delay line on virtual time,
Zenoh on the wall clock). Each tick a node sends at most one frame on its
direction's key (`m2s_frame` -> telehaptic/<session>/m2s/frame), carrying the
streams that have something to send. The stream names have one spelling, the
summary's (docs/contract.md).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Protocol

from .config import Config
from .wire import (
    M2S,
    S2M,
    CmdMsg,
    Echo,
    Frame,
    GuideMsg,
    Message,
    WaveMsg,
    encode_frame,
    part_bytes,
)

M2S_WAVE, M2S_CMD, S2M_WAVE, S2M_GUIDE = "m2s_wave", "m2s_cmd", "s2m_wave", "s2m_guide"
STREAMS = (M2S_WAVE, M2S_CMD, S2M_WAVE, S2M_GUIDE)
M2S_FRAME, S2M_FRAME = "m2s_frame", "s2m_frame"  # the link's keys: one frame per direction
FRAMES = (M2S_FRAME, S2M_FRAME)
SENDS = {"master": (M2S_FRAME,), "slave": (S2M_FRAME,)}
DIRECTION = {M2S_FRAME: M2S, S2M_FRAME: S2M}
STREAMS_OF = {M2S: {M2S_WAVE: WaveMsg, M2S_CMD: CmdMsg}, S2M: {S2M_WAVE: WaveMsg, S2M_GUIDE: GuideMsg}}


def stream_of(direction: str, msg: Message) -> str:
    """The stream a frame's part belongs to."""
    return f"{direction}_{'wave' if isinstance(msg, WaveMsg) else 'cmd' if isinstance(msg, CmdMsg) else 'guide'}"


class Link(Protocol):
    """One side's end of the link."""

    @property
    def exact(self) -> bool:
        """A constant delay that loses, reorders and bunches nothing, so that a tick
        without a sample is a sample withheld by the sender's deadband (the
        reconstruction may credit it; eq. 3-13)."""
        ...

    def send(self, key: str, data: bytes) -> None: ...

    def drain(self, key: str) -> list[bytes]: ...


def taken_as_exact(cfg: Config, link_exact: bool) -> bool:
    """Whether the nodes credit a tick without a sample at once, as on an exact link: only a
    link that is exact (a simulated constant delay; a real link never is) where the profile
    allows it (link.exact = "ideal", the thesis's simulations). Both drivers ask this, so that
    `sim` and `run` decide alike: by default the playout and its proof run on every link."""
    return link_exact and cfg.link.exact == "ideal"


# A person's quit is sent (the master's wheel this slow), taken (the robot this slow: a forged
# quit moves nothing) and, in `sim`, ends the session only at this speed: one rule, both drivers.
QUIT_STOPPED_MPS = 0.02


@dataclass
class Tally:
    """One stream's counts: the values offered, the values sent and the bytes of its parts
    (the summary's `samples`, `sent`, `message_bps`)."""

    samples: int = 0
    sent: int = 0
    message_bytes: int = 0

    def as_tuple(self) -> tuple[int, int, int]:
        return self.samples, self.sent, self.message_bytes


@dataclass
class FrameOutbox:
    """One direction's sender: frames the tick's parts (none: nothing is sent), numbers
    the frames, counts them and each stream's values and bytes."""

    direction: str
    epoch: int
    seq: int = 0
    frames: int = 0
    frame_bytes: int = 0
    tallies: dict[str, Tally] = field(default_factory=dict)

    def __post_init__(self) -> None:
        self.tallies = {s: Tally() for s in STREAMS_OF[self.direction]}

    def offer(
        self,
        tick: int,
        time_ns: int,
        parts: dict[str, tuple[Message | None, int, bool]],
        echo: Echo | None = None,
        echo_alone: bool = False,
    ) -> bytes | None:
        """`parts`: stream -> (message or None, values it carries, offered this tick). A coded
        stream (the waves) is offered its values every tick, sent or not; the others when due.
        `echo` rides on the frame; `echo_alone`: it is worth a frame of its own."""
        carried = []
        for stream, (msg, values, offered) in parts.items():
            tally = self.tallies[stream]
            if offered or msg is not None:
                tally.samples += values
            if msg is not None:
                tally.sent += values
                tally.message_bytes += part_bytes(msg)
                carried.append(msg)
        if not carried and not (echo is not None and echo_alone):
            return None
        self.seq += 1
        data = encode_frame(Frame(self.direction, self.epoch, self.seq, tick, time_ns, tuple(carried), echo))
        self.frames += 1
        self.frame_bytes += len(data)
        return data

    def report(self) -> dict[str, int]:
        return {"frames": self.frames, "bytes": self.frame_bytes}
