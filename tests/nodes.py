"""Helpers for the node tests: a hand-fed link and message makers."""

from telehaptic.common.ports import DIRECTION, stream_of
from telehaptic.common.wire import CmdMsg, Frame, GuideMsg, WaveMsg, decode_frame, encode_frame

MS = 1_000_000


class HandLink:
    """A Link whose inbound messages the test puts in by hand, by stream; the messages of one
    direction with the same seq travel in one frame. What is sent is kept, frame by frame."""

    def __init__(self, exact=True):
        self.exact = exact
        self.inbound: dict[str, dict[int, list]] = {}
        self.sent: list[tuple[str, bytes]] = []

    def put(self, stream, msg):
        direction = stream.split("_")[0]
        self.inbound.setdefault(f"{direction}_frame", {}).setdefault(msg.seq, []).append(msg)

    def send(self, key, data):
        self.sent.append((key, data))

    def drain(self, key):
        pending = self.inbound.pop(key, {})
        out = []
        for seq, parts in sorted(pending.items()):
            head = parts[0]
            out.append(encode_frame(Frame(DIRECTION[key], head.epoch, seq, head.tick, head.time_ns, tuple(parts))))
        return out

    def frames(self):
        """The frames sent, decoded, in order."""
        return [decode_frame(data, DIRECTION[key]) for key, data in self.sent]

    def count(self, stream):
        """Messages sent on `stream` (parts of the frames sent)."""
        n = 0
        for key, data in self.sent:
            direction = DIRECTION[key]
            n += sum(stream_of(direction, m) == stream for m in decode_frame(data, direction).parts)
        return n


def cmd(seq, t_ns, omega=0.0, epoch=9):
    return CmdMsg(epoch, seq, seq, t_ns, omega)


def wave(seq, t_ns, value, energy, epoch=9):
    return WaveMsg(epoch, seq, seq, t_ns, (value,), energy)


def guide(seq, t_ns, gamma=0.0, state=0, cap=0.5, phi=0.0, force=0.0, epoch=9):
    return GuideMsg(epoch, seq, seq, t_ns, gamma, state, cap, 1.0, 1.0, phi, force)
