"""Helpers for the node tests: a hand-fed link and message makers."""

from telehaptic.common.wire import CmdMsg, GuideMsg, WaveMsg, encode

MS = 1_000_000


class HandLink:
    """A Link whose inbound payloads the test puts in by hand; what is sent is kept."""

    def __init__(self, exact=True):
        self.exact = exact
        self.inbound: dict[str, list[bytes]] = {}
        self.sent: list[tuple[str, bytes]] = []

    def put(self, stream, msg):
        self.inbound.setdefault(stream, []).append(encode(msg))

    def send(self, stream, data):
        self.sent.append((stream, data))

    def drain(self, stream):
        return self.inbound.pop(stream, [])

    def count(self, stream):
        return sum(s == stream for s, _ in self.sent)


def cmd(seq, t_ns, omega=0.0, epoch=9):
    return CmdMsg(epoch, seq, seq, t_ns, omega)


def wave(seq, t_ns, value, energy, epoch=9):
    return WaveMsg(epoch, seq, seq, t_ns, (value,), energy)


def guide(seq, t_ns, gamma=0.0, state=0, cap=0.5, phi=0.0, force=0.0, epoch=9):
    return GuideMsg(epoch, seq, seq, t_ns, gamma, state, cap, 1.0, 1.0, phi, force)
