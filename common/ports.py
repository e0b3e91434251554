"""Message ports of a node: the link it is given, and one port per stream.

A node (slave.node, master.node) receives and sends bytes only through a
`Link`; the driver decides what the link is (a delay line on virtual time,
Zenoh on the wall clock). The stream names have one spelling, the summary's
(docs/contract.md); the Zenoh key of `m2s_wave` is `telehaptic/<session>/m2s/wave`.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Generic, Protocol

from .errors import WireError
from .wire import M, Message, SeqGuard, decode, encode

M2S_WAVE, M2S_CMD, S2M_WAVE, S2M_GUIDE = "m2s_wave", "m2s_cmd", "s2m_wave", "s2m_guide"
STREAMS = (M2S_WAVE, M2S_CMD, S2M_WAVE, S2M_GUIDE)
SENDS = {"master": (M2S_WAVE, M2S_CMD), "slave": (S2M_WAVE, S2M_GUIDE)}


class Link(Protocol):
    """One side's end of the link."""

    @property
    def exact(self) -> bool:
        """A constant delay that loses, reorders and bunches nothing, so that a tick
        without a sample is a sample withheld by the sender's deadband (the
        reconstruction may credit it; eq. 3-13)."""
        ...

    def send(self, stream: str, data: bytes) -> None: ...

    def drain(self, stream: str) -> list[bytes]: ...


@dataclass
class Inbox(Generic[M]):
    """One stream's receiver: decodes untrusted bytes, drops stale and replayed ones
    (SeqGuard), counts both, and keeps the newest valid message of each batch."""

    expect: type[M]
    guard: SeqGuard = field(default_factory=SeqGuard)
    accepted: int = 0
    rejected: int = 0

    @classmethod
    def since(cls, expect: type[M], start_ns: int) -> Inbox[M]:
        """An inbox that refuses anything sent before start_ns (its process's start)."""
        return cls(expect, SeqGuard(min_time_ns=start_ns))

    def take(self, payloads: list[bytes]) -> M | None:
        newest = None
        for data in payloads:
            try:
                msg = decode(data, self.expect)
                self.guard = self.guard.accept(msg)
            except WireError:
                self.rejected += 1
                continue
            self.accepted += 1
            newest = msg
        return newest


@dataclass
class Outbox:
    """One stream's sender: counts the values offered, the values sent and the message
    bytes (the summary's `samples`, `sent`, `message_bps`), and encodes."""

    samples: int = 0
    sent: int = 0
    message_bytes: int = 0

    def offer(self, msg: Message | None, values: int = 1, coded: bool = True) -> bytes | None:
        """A tick's message (or None) as bytes to send. A coded stream (the waves) was
        offered its values this tick whether or not it sends them; an uncoded one
        (cmd, guide) only when it has a message."""
        if coded or msg is not None:
            self.samples += values
        if msg is None:
            return None
        data = encode(msg)
        self.sent += values
        self.message_bytes += len(data)
        return data

    def as_tuple(self) -> tuple[int, int, int]:
        return self.samples, self.sent, self.message_bytes
