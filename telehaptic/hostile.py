"""Hostile payloads for the fuzzers (tests, bench/soak.py): every kind of message
a receiver must refuse and count in `rejected`.

Kinds: random bytes, truncated and oversized real messages, a wrong version,
a wrong kind for the key, NaN/inf values, negative or huge integers, a
replay of a real message already seen, and an out-of-order copy (same epoch,
an older seq). Not here, on purpose: a well-formed message with a fresh
epoch and the current time. It is indistinguishable from a restarted peer;
keeping it out is the job of authentication (docs/reliability.md).
"""

from __future__ import annotations

import math
from dataclasses import replace

import msgpack
import numpy as np

from telehaptic.common.wire import MAX_MESSAGE_BYTES, VERSION, CmdMsg, GuideMsg, Message, WaveMsg, decode, encode

KINDS = ("random", "truncated", "oversized", "version", "wrong_kind", "nonfinite", "bad_int", "replay", "out_of_order")


def _head(msg: Message) -> list:
    return msgpack.unpackb(encode(msg))


def hostile(kind: str, real: bytes, expect: type, rng: np.random.Generator) -> bytes:
    """One hostile payload of `kind`, made from `real` (a real message of this
    stream that the receiver has already accepted)."""
    msg = decode(real, expect)
    if kind == "random":
        return rng.bytes(int(rng.integers(0, 400)))
    if kind == "truncated":
        return real[: int(rng.integers(0, len(real)))]
    if kind == "oversized":
        return real + rng.bytes(MAX_MESSAGE_BYTES + int(rng.integers(1, 2000)))
    fields = _head(msg)
    if kind == "version":
        fields[0] = VERSION + int(rng.integers(1, 100))
    elif kind == "wrong_kind":
        fields[1] = {WaveMsg: 2, CmdMsg: 3, GuideMsg: 1}[expect]
    elif kind == "nonfinite":
        bad = [math.nan, math.inf, -math.inf][int(rng.integers(0, 3))]
        if expect is WaveMsg:
            fields[6] = [bad]
        else:
            fields[6] = bad
    elif kind == "bad_int":
        fields[2 + int(rng.integers(0, 4))] = [-1, 2**64 - 1, "x", None][int(rng.integers(0, 4))]
    elif kind == "replay":
        return real
    elif kind == "out_of_order":
        return encode(replace(msg, seq=max(0, msg.seq - 1 - int(rng.integers(0, 5))), time_ns=msg.time_ns + 1))
    else:
        raise ValueError(f"unknown hostile kind {kind!r}")
    return msgpack.packb(fields)
