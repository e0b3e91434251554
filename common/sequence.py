"""The sequence guard: which of a sender's valid frames (or messages) are new enough to act
on. Every frame carries its sender's epoch (one run of the process), a sequence number and
the time it was sent (common/wire.py)."""

from __future__ import annotations

from dataclasses import dataclass

from .errors import SeqJump, StaleMessage
from .wire import Frame, Message

# A sender sends at most one frame a tick and ticks at most at session.rate_hz's bound
# (10 kHz): between two of its frames its sequence cannot advance faster than this, with
# SEQ_JUMP_SLACK for frames stamped in the same nanosecond tick of a coarse clock.
MAX_FRAMES_PER_S = 10_000
SEQ_JUMP_SLACK = 64


@dataclass(frozen=True)
class SeqGuard:
    """Drops stale and replayed messages.

    Within an epoch (one run of the sender) a message is accepted only if its
    seq is newer, and no further ahead than its sender could have counted in the
    time between the two (MAX_FRAMES_PER_S): a forged frame with a sequence far ahead
    would otherwise make every real one "not newer" (SeqJump). A message of another
    epoch is a restarted sender only if it was sent after the last accepted one: a
    replay of an older epoch's messages is refused. Nothing sent before `min_time_ns`
    is accepted: a receiver sets it to its own start, so that a restarted slave never
    acts on commands sent before it started.
    """

    epoch: int | None = None
    last_seq: int | None = None
    min_time_ns: int = 0
    last_time_ns: int = 0

    def accept(self, msg: Message | Frame) -> SeqGuard:
        if msg.time_ns < self.min_time_ns:
            raise StaleMessage(f"message sent at {msg.time_ns} ns, before {self.min_time_ns} ns")
        if msg.epoch == self.epoch and self.last_seq is not None:
            if msg.seq <= self.last_seq:
                raise StaleMessage(f"seq {msg.seq} is not newer than {self.last_seq}")
            could = max(0, msg.time_ns - self.last_time_ns) * MAX_FRAMES_PER_S // 10**9 + SEQ_JUMP_SLACK
            if msg.seq - self.last_seq > could:
                raise SeqJump(f"seq {msg.seq} is {msg.seq - self.last_seq} ahead of {self.last_seq}, at most {could}")
        elif self.epoch is not None and msg.time_ns <= self.last_time_ns:
            raise StaleMessage(
                f"epoch {msg.epoch} message sent at {msg.time_ns} ns, not after the last "
                f"accepted one ({self.last_time_ns} ns): a replay"
            )
        return SeqGuard(msg.epoch, msg.seq, self.min_time_ns, max(self.last_time_ns, msg.time_ns))
