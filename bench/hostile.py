"""Hostile payloads for the fuzzers (tests, bench/soak.py): every kind of frame
a receiver must refuse and count in `rejected`.

Kinds: random bytes, truncated and oversized real frames, a wrong version,
a part of the other direction (a guide on m2s, a cmd on s2m), NaN/inf
values, negative or huge integers, a replay of a real frame already seen,
an out-of-order copy (same epoch, an older seq), and an extreme one: the real
epoch, a far-ahead seq, and a value beyond what any port produces (a wave or
energy of 1e300, a 1e300 rad/s command, a 1e300 N force in the guidance),
which must be refused before it moves the sequence guard; and one from the
future: a fresh epoch stamped 2**63 - 1 ns or an hour ahead (once
accepted, every real frame after it would be refused as a replay). ROLE_KINDS adds one
for the distributed roles only: a fresh epoch stamped with the present and no echo, which
their handshake refuses (a simulated session has none). Not here, on purpose: such a frame
with a valid echo of the receiver's frames. It is indistinguishable from a restarted peer
once the one in control is silent; keeping it out is the job of authentication
(docs/reliability.md).
"""

from __future__ import annotations

import math

import msgpack
import numpy as np

from telehaptic.common.wire import M2S, MAX_MESSAGE_BYTES, VERSION, decode_frame

KINDS = (
    "random",
    "truncated",
    "oversized",
    "version",
    "wrong_kind",
    "nonfinite",
    "bad_int",
    "replay",
    "out_of_order",
    "extreme",
    "future",
)
ROLE_KINDS = (*KINDS, "fresh_epoch")
_GUIDE = [0.0, 0, 0.5, 1.0, 1.0, 0.0, 0.0]


def hostile(kind: str, real: bytes, direction: str, rng: np.random.Generator) -> bytes:
    """One hostile payload of `kind`, made from `real` (a real frame of this direction
    that the receiver has already accepted)."""
    decode_frame(real, direction)  # a real frame, or the caller is wrong
    if kind == "random":
        return rng.bytes(int(rng.integers(0, 400)))
    if kind == "truncated":
        return real[: int(rng.integers(0, len(real)))]
    if kind == "oversized":
        return real + rng.bytes(MAX_MESSAGE_BYTES + int(rng.integers(1, 2000)))
    if kind == "replay":
        return real
    fields = msgpack.unpackb(real)
    if kind == "version":
        fields[0] = VERSION + int(rng.integers(1, 100))
    elif kind == "wrong_kind":  # the other direction's part in the second slot
        fields[6] = list(_GUIDE) if direction == M2S else 0.1
    elif kind == "nonfinite":
        bad = [math.nan, math.inf, -math.inf][int(rng.integers(0, 3))]
        if fields[5] is not None:
            fields[5] = [[bad], fields[5][1]]
        else:
            fields[6] = bad if direction == M2S else [bad, *_GUIDE[1:]]
    elif kind == "bad_int":
        fields[1 + int(rng.integers(0, 4))] = [-1, 2**64 - 1, "x", None][int(rng.integers(0, 4))]
    elif kind == "extreme":
        fields[2] += 2**40  # were it accepted, every real frame after it would look stale
        if fields[5] is not None and rng.integers(0, 2) == 0:
            value, energy = fields[5][0][0], fields[5][1]
            fields[5] = [[1e300], energy] if rng.integers(0, 2) == 0 else [[value], 1e300]
        elif direction == M2S:
            fields[6] = 1e300
        else:
            fields[6] = [0.0, 0, 0.5, 1.0, 1.0, 0.0, 1e300]
    elif kind == "future":
        fields[1] = (fields[1] + 1 + int(rng.integers(0, 2**31))) % 2**32  # a fresh epoch
        fields[4] = 2**63 - 1 if rng.integers(0, 2) == 0 else fields[4] + 3600 * 10**9
    elif kind == "fresh_epoch":  # a restarted peer's frame, but no handshake: no echo
        fields[1] = (fields[1] + 1 + int(rng.integers(0, 2**31))) % 2**32
        fields = fields[:7]
    elif kind == "out_of_order":
        fields[2] = max(0, fields[2] - 1 - int(rng.integers(0, 5)))
        fields[4] += 1
    else:
        raise ValueError(f"unknown hostile kind {kind!r}")
    return msgpack.packb(fields)
