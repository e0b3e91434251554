"""Versioned msgpack messages for the streams of docs/contract.md, and a strict
decoder for untrusted bytes.

Layout: a msgpack array [version, kind, epoch, seq, tick, time_ns, *body].
  epoch    32-bit id of the sending process's session (a restart changes it)
  seq      per-stream sequence number, +1 per message
  tick     the sender's control tick the values belong to
  time_ns  the sender's clock at sending (virtual or wall), ns
Bodies:
  wave   [values (1-8 floats), energy_j]   (energy: cumulative u^2/2 dt sent so far)
  cmd    [omega_radps]                     (also the keepalive, >= 5 Hz)
  guide  [gamma_rad, state, speed_cap_mps, x_m, y_m, phi_rad, force_s]
         (force_s: the haptic force F_s the slave generated, for the master's
         transparency observer and the operator's view)

`decode` raises only WireError, whatever the bytes.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TypeVar, overload

import msgpack

from .errors import StaleMessage, WireError

VERSION = 2  # 2: guide carries force_s
MAX_MESSAGE_BYTES = 256
MAX_VALUES = 8
KIND_WAVE, KIND_CMD, KIND_GUIDE = 1, 2, 3
_U32 = 2**32
_U63 = 2**63


@dataclass(frozen=True)
class WaveMsg:
    epoch: int
    seq: int
    tick: int
    time_ns: int
    values: tuple[float, ...]
    energy_j: float


@dataclass(frozen=True)
class CmdMsg:
    epoch: int
    seq: int
    tick: int
    time_ns: int
    omega_radps: float


@dataclass(frozen=True)
class GuideMsg:
    epoch: int
    seq: int
    tick: int
    time_ns: int
    gamma_rad: float
    state: int
    speed_cap_mps: float
    x_m: float
    y_m: float
    phi_rad: float
    force_s: float


Message = WaveMsg | CmdMsg | GuideMsg
_KIND_OF = {WaveMsg: KIND_WAVE, CmdMsg: KIND_CMD, GuideMsg: KIND_GUIDE}


def encode(msg: Message) -> bytes:
    """The message as bytes (floats as float64, so a round trip is exact)."""
    head = [VERSION, _KIND_OF[type(msg)], msg.epoch, msg.seq, msg.tick, msg.time_ns]
    if isinstance(msg, WaveMsg):
        body = [[float(v) for v in msg.values], float(msg.energy_j)]
    elif isinstance(msg, CmdMsg):
        body = [float(msg.omega_radps)]
    else:
        body = [
            float(msg.gamma_rad),
            int(msg.state),
            float(msg.speed_cap_mps),
            float(msg.x_m),
            float(msg.y_m),
            float(msg.phi_rad),
            float(msg.force_s),
        ]
    return msgpack.packb(head + body, use_bin_type=True)


def _int(obj: object, what: str, upper: int) -> int:
    if isinstance(obj, bool) or not isinstance(obj, int) or not 0 <= obj < upper:
        raise WireError(f"{what} must be an integer in [0, {upper})")
    return obj


def _float(obj: object, what: str) -> float:
    if isinstance(obj, bool) or not isinstance(obj, (int, float)):
        raise WireError(f"{what} must be a number")
    value = float(obj)
    if not math.isfinite(value):
        raise WireError(f"{what} must be finite")
    return value


M = TypeVar("M", WaveMsg, CmdMsg, GuideMsg)


@overload
def decode(data: bytes, expect: type[M]) -> M: ...
@overload
def decode(data: bytes, expect: None = None) -> Message: ...


def decode(data: bytes, expect: type | None = None) -> Message:
    """Decode and validate untrusted bytes; raise WireError for anything else."""
    if not isinstance(data, (bytes, bytearray, memoryview)):
        raise WireError("payload must be bytes")
    if len(data) > MAX_MESSAGE_BYTES:
        raise WireError(f"message of {len(data)} bytes exceeds {MAX_MESSAGE_BYTES}")
    try:
        obj = msgpack.unpackb(
            bytes(data),
            raw=False,
            strict_map_key=True,
            use_list=True,
            max_str_len=64,
            max_bin_len=64,
            max_array_len=16,
            max_map_len=0,
            max_ext_len=0,
        )
    except (ValueError, msgpack.UnpackException, TypeError, OverflowError, RecursionError) as exc:
        raise WireError(f"not msgpack ({type(exc).__name__})") from None
    if not isinstance(obj, list) or len(obj) < 6:
        raise WireError("not a message array")
    if isinstance(obj[0], bool) or obj[0] != VERSION:
        raise WireError(f"unsupported version {obj[0]!r}")
    kind = obj[1]
    head = (
        _int(obj[2], "epoch", _U32),
        _int(obj[3], "seq", _U63),
        _int(obj[4], "tick", _U63),
        _int(obj[5], "time_ns", _U63),
    )
    body = obj[6:]
    msg: Message
    if kind == KIND_WAVE and not isinstance(kind, bool):
        if len(body) != 2 or not isinstance(body[0], list) or not 1 <= len(body[0]) <= MAX_VALUES:
            raise WireError("wave body must be [values, energy_j]")
        values = tuple(_float(v, "wave value") for v in body[0])
        msg = WaveMsg(*head, values, _float(body[1], "energy_j"))
    elif kind == KIND_CMD and not isinstance(kind, bool):
        if len(body) != 1:
            raise WireError("cmd body must be [omega_radps]")
        msg = CmdMsg(*head, _float(body[0], "omega_radps"))
    elif kind == KIND_GUIDE and not isinstance(kind, bool):
        if len(body) != 7:
            raise WireError("guide body must have 7 fields")
        msg = GuideMsg(
            *head,
            _float(body[0], "gamma_rad"),
            _int(body[1], "state", 5),
            _float(body[2], "speed_cap_mps"),
            _float(body[3], "x_m"),
            _float(body[4], "y_m"),
            _float(body[5], "phi_rad"),
            _float(body[6], "force_s"),
        )
    else:
        raise WireError(f"unknown message kind {kind!r}")
    if expect is not None and not isinstance(msg, expect):
        raise WireError(f"expected a {expect.__name__}, got a {type(msg).__name__}")
    return msg


@dataclass(frozen=True)
class SeqGuard:
    """Drops stale and replayed messages.

    Within an epoch (one run of the sender) a message is accepted only if its
    seq is newer. A message of another epoch is a restarted sender only if it
    was sent after the last accepted one: a replay of an older epoch's
    messages is refused. Nothing sent before `min_time_ns` is accepted: a
    receiver sets it to its own start, so that a restarted slave never acts
    on commands sent before it started.
    """

    epoch: int | None = None
    last_seq: int | None = None
    min_time_ns: int = 0
    last_time_ns: int = 0

    def accept(self, msg: Message) -> SeqGuard:
        if msg.time_ns < self.min_time_ns:
            raise StaleMessage(f"message sent at {msg.time_ns} ns, before {self.min_time_ns} ns")
        if msg.epoch == self.epoch:
            if self.last_seq is not None and msg.seq <= self.last_seq:
                raise StaleMessage(f"seq {msg.seq} is not newer than {self.last_seq}")
        elif self.epoch is not None and msg.time_ns <= self.last_time_ns:
            raise StaleMessage(
                f"epoch {msg.epoch} message sent at {msg.time_ns} ns, not after the last "
                f"accepted one ({self.last_time_ns} ns): a replay"
            )
        return SeqGuard(msg.epoch, msg.seq, self.min_time_ns, max(self.last_time_ns, msg.time_ns))
