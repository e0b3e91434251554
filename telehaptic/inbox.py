"""Receiving side of a stream: decode untrusted bytes, drop stale ones, count the rest."""

from __future__ import annotations

from dataclasses import dataclass, field

from telehaptic.common.errors import WireError
from telehaptic.common.wire import Message, SeqGuard, decode


@dataclass
class Inbox:
    """One stream's receiver: keeps the newest valid message of each batch."""

    expect: type
    guard: SeqGuard = field(default_factory=SeqGuard)
    accepted: int = 0
    rejected: int = 0

    @classmethod
    def since(cls, expect: type, start_ns: int) -> "Inbox":
        """An inbox that refuses anything sent before start_ns (this process's start)."""
        return cls(expect, SeqGuard(min_time_ns=start_ns))

    def take(self, payloads: list[bytes]) -> Message | None:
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
