"""Versioned msgpack frames for the streams of docs/contract.md, and a strict
decoder for untrusted bytes.

One frame per direction per tick, carrying that direction's streams when they
have something to send (a tick where nothing is due sends nothing):

  [version, epoch, seq, tick, time_ns, wave, cmd_or_guide(, echo)]   (protocol 5)
  epoch    32-bit id of the sending process's session (a restart changes it)
  seq      per-direction sequence number, +1 per frame
  tick     the sender's control tick the values belong to
  time_ns  the sender's clock at sending (virtual or wall), ns
  wave     nil | [values (1-8 floats), energy_j(, ref_tick)]  (energy: cumulative u^2/2 dt sent
           so far; ref_tick, s2m with deadband.predict "echo" only (protocol 8): the master tick
           the slave's forward stream had reached at this sample, common/echo.py)

Every value travels as a 32-bit float, as section 5-1-1 counts a sample; the wave
encoders emit samples that 32 bits hold exactly (`sample32`), so the sender's
energy account and the receiver's agree to the bit. The energy term stays a
64-bit float: it is a running sum that the receiver's passivity check compares
with its own, and 32 bits would round it by more than a sample's energy.
  echo     (distributed sessions) absent | [peer_time_ns, hold_ns, accepted_epoch]:
           the time_ns of the newest peer frame this side heard, how long it held it
           before this frame left, and the peer epoch it accepts (nil: none yet). The
           four stamps of NTP's on-wire exchange: the receiver gets the round trip and
           the clocks' offset from it (common/clock.py), and a new epoch is accepted only
           with an echo of one of the receiver's own stamps (a handshake). It rides on a
           frame that leaves anyway: on every frame until the peer has accepted this epoch,
           then every transport.clock_refresh_s.
The integers are msgpack's smallest (seq and tick fit 1-5 bytes); time_ns stays
absolute (9 bytes), because the guards compare it across epochs and with the
receiver's start.
  m2s:     cmd nil | omega_radps | [heading_offset_rad] | false   (also the keep-alive; the
           second with operator.heading "local", protocol 6: the operator's heading relative
           to the gamma_c it saw, which the robot tracks itself, eq. 4-2 on its own heading;
           false, protocol 7: a person's hand is off the wheel (the dead-man let go, or a
           quit), and the robot stops on its own side, as for a stale command, instead of
           waiting for the wave to bring the wheel's rest a round trip later)
  s2m:     guide nil | [gamma_rad, state, speed_cap_mps, x_m, y_m, phi_rad, force_s(, cmd_tick)]
           (force_s: the haptic force F_s the slave generated, for the master's
           transparency observer and the operator's view; cmd_tick, with
           operator.heading "predicted" only (protocol 6): the newest master tick
           whose command the pose has integrated, for the master's heading
           predictor, master/predictor.py)

The streams' messages (WaveMsg, CmdMsg, GuideMsg) are the frame's parts as
the steps use them; they carry the frame's epoch, seq, tick and time.
`decode_frame` raises only WireError, whatever the bytes.
"""

from __future__ import annotations

import math
import struct
from dataclasses import dataclass
from typing import TypeVar

import msgpack

from .errors import WireError

VERSION = 8  # 2: guide has force_s; 3: one frame a tick; 4: 32-bit values; 5: echo; 6: guide cmd_tick; 7: let go;
#             8: wave ref_tick
MAX_MESSAGE_BYTES = 256
MAX_VALUES = 8
_U32 = 2**32
_U63 = 2**63
_PACK32 = msgpack.Packer(use_bin_type=True, use_single_float=True)  # floats as 32 bits
_PACK64 = msgpack.Packer(use_bin_type=True)


def sample32(value: float) -> float:
    """The 32-bit float nearest `value`: a wave sample as the frame carries it."""
    return struct.unpack("<f", struct.pack("<f", value))[0]


@dataclass(frozen=True)
class WaveMsg:
    epoch: int
    seq: int
    tick: int
    time_ns: int
    values: tuple[float, ...]
    energy_j: float
    ref_tick: int | None = None  # deadband.predict "echo": the master tick the slave had reached (common/echo.py)


@dataclass(frozen=True)
class CmdMsg:
    epoch: int
    seq: int
    tick: int
    time_ns: int
    omega_radps: float
    heading_offset_rad: float | None = None  # operator.heading "local": the operator's heading from gamma_c
    released: bool = False  # a person's hand is off the wheel: the robot stops (protocol 7)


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
    cmd_tick: int | None = None  # operator.heading "predicted": the master tick the pose has integrated


Message = WaveMsg | CmdMsg | GuideMsg


@dataclass(frozen=True)
class Echo:
    """A frame's echo of the newest peer frame its sender heard (the module's docstring)."""

    time_ns: int  # that frame's time_ns (the peer's clock)
    hold_ns: int  # how long the sender held it before this frame left (its own clock)
    accepted_epoch: int | None  # the peer epoch the sender accepts, None: none yet


M = TypeVar("M", WaveMsg, CmdMsg, GuideMsg)


M2S, S2M = "m2s", "s2m"


@dataclass(frozen=True)
class Frame:
    """One direction's frame: its header and the parts (at most one wave and one cmd
    (m2s) or guide (s2m)), as the streams' messages."""

    direction: str
    epoch: int
    seq: int
    tick: int
    time_ns: int
    parts: tuple[Message, ...] = ()
    echo: Echo | None = None

    def part(self, kind: type[M]) -> M | None:
        for msg in self.parts:
            if isinstance(msg, kind):
                return msg
        return None


_F32_MAX = 3.4028234663852886e38


def _f32(value: float) -> float:
    if not abs(value) <= _F32_MAX:
        raise ValueError(f"{value!r} does not fit a 32-bit float")
    return float(value)


def _wave_bytes(msg: WaveMsg) -> bytes:
    # [values as 32 bits, energy_j as 64(, ref_tick)]: msgpack objects after a 2- or 3-array header
    body = _PACK32.pack([_f32(v) for v in msg.values]) + _PACK64.pack(float(msg.energy_j))
    if msg.ref_tick is None:
        return b"\x92" + body
    return b"\x93" + body + _PACK64.pack(int(msg.ref_tick))


def _guide_body(msg: GuideMsg) -> list:
    body = [
        _f32(msg.gamma_rad),
        int(msg.state),
        _f32(msg.speed_cap_mps),
        _f32(msg.x_m),
        _f32(msg.y_m),
        _f32(msg.phi_rad),
        _f32(msg.force_s),
    ]
    return body if msg.cmd_tick is None else [*body, int(msg.cmd_tick)]


def part_packed(msg: Message) -> bytes:
    """A part as the frame carries it (its bytes are the stream's share of the frame)."""
    if isinstance(msg, WaveMsg):
        return _wave_bytes(msg)
    if isinstance(msg, CmdMsg):
        if msg.released:
            return _PACK32.pack(False)
        if msg.heading_offset_rad is not None:
            return _PACK32.pack([_f32(msg.heading_offset_rad)])
        return _PACK32.pack(_f32(msg.omega_radps))
    return _PACK32.pack(_guide_body(msg))


def part_bytes(msg: Message) -> int:
    return len(part_packed(msg))


def part_sizes(data: bytes) -> tuple[int | None, int | None]:
    """The bytes `part_bytes` counts for each part of a frame this process encoded: its wave
    and its cmd or guide (None where the frame carries nil), read from the frame's layout
    without decoding a value. For the telemetry's packet counts; untrusted bytes go to
    `decode_frame`."""
    unpacker = msgpack.Unpacker()
    unpacker.feed(data)
    unpacker.read_array_header()
    for _ in range(5):  # version, epoch, seq, tick, time_ns
        unpacker.skip()
    sizes: list[int | None] = []
    for _ in range(2):
        start = unpacker.tell()
        unpacker.skip()
        sizes.append(None if data[start] == 0xC0 else unpacker.tell() - start)  # 0xc0: nil
    return sizes[0], sizes[1]


def encode_frame(frame: Frame) -> bytes:
    """The frame as bytes: a 7-array of msgpack objects, 8 with an echo (docs/contract.md)."""
    second: type[CmdMsg] | type[GuideMsg] = CmdMsg if frame.direction == M2S else GuideMsg
    for msg in frame.parts:
        if not isinstance(msg, (WaveMsg, second)):
            raise ValueError(f"a {frame.direction} frame carries no {type(msg).__name__}")
    wave = frame.part(WaveMsg)
    other: Message | None = frame.part(CmdMsg) if frame.direction == M2S else frame.part(GuideMsg)
    head = _PACK64.pack(VERSION) + b"".join(
        _PACK64.pack(n) for n in (frame.epoch, frame.seq, frame.tick, frame.time_ns)
    )
    nil = _PACK64.pack(None)
    body = (nil if wave is None else _wave_bytes(wave)) + (nil if other is None else part_packed(other))
    if frame.echo is None:
        return b"\x97" + head + body
    e = frame.echo
    return b"\x98" + head + body + _PACK64.pack([e.time_ns, e.hold_ns, e.accepted_epoch])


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


def _unpack(data: bytes) -> object:
    if not isinstance(data, (bytes, bytearray, memoryview)):
        raise WireError("payload must be bytes")
    if len(data) > MAX_MESSAGE_BYTES:
        raise WireError(f"message of {len(data)} bytes exceeds {MAX_MESSAGE_BYTES}")
    try:
        return msgpack.unpackb(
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


def _decode_wave(body: object, head: tuple[int, int, int, int]) -> WaveMsg:
    if not isinstance(body, list) or len(body) not in (2, 3) or not isinstance(body[0], list):
        raise WireError("wave must be [values, energy_j] or [values, energy_j, ref_tick]")
    if not 1 <= len(body[0]) <= MAX_VALUES:
        raise WireError(f"wave must carry 1 to {MAX_VALUES} values")
    values = tuple(_float(v, "wave value") for v in body[0])
    ref = _int(body[2], "ref_tick", _U63) if len(body) == 3 else None
    return WaveMsg(*head, values, _float(body[1], "energy_j"), ref)


def _decode_cmd(body: object, head: tuple[int, int, int, int]) -> CmdMsg:
    if body is False:  # a person let go (protocol 7)
        return CmdMsg(*head, 0.0, None, True)
    if isinstance(body, list):  # operator.heading "local": [heading_offset_rad]
        if len(body) != 1:
            raise WireError("cmd must be omega_radps or [heading_offset_rad]")
        return CmdMsg(*head, 0.0, _float(body[0], "heading_offset_rad"))
    return CmdMsg(*head, _float(body, "omega_radps"))


def _decode_guide(body: object, head: tuple[int, int, int, int]) -> GuideMsg:
    if not isinstance(body, list) or len(body) not in (7, 8):
        raise WireError("guide must have 7 fields, or 8 with cmd_tick")
    return GuideMsg(
        *head,
        _float(body[0], "gamma_rad"),
        _int(body[1], "state", 5),
        _float(body[2], "speed_cap_mps"),
        _float(body[3], "x_m"),
        _float(body[4], "y_m"),
        _float(body[5], "phi_rad"),
        _float(body[6], "force_s"),
        _int(body[7], "cmd_tick", _U63) if len(body) == 8 else None,
    )


def decode_frame(data: bytes, direction: str) -> Frame:
    """Decode and validate an untrusted frame of `direction` ("m2s" or "s2m"); raise
    WireError for anything else."""
    obj = _unpack(data)
    if not isinstance(obj, list) or len(obj) not in (7, 8):
        raise WireError("not a frame array")
    if isinstance(obj[0], bool) or obj[0] != VERSION:
        raise WireError(f"unsupported version {obj[0]!r}")
    head = (
        _int(obj[1], "epoch", _U32),
        _int(obj[2], "seq", _U63),
        _int(obj[3], "tick", _U63),
        _int(obj[4], "time_ns", _U63),
    )
    parts: list[Message] = []
    if obj[5] is not None:
        parts.append(_decode_wave(obj[5], head))
    if obj[6] is not None:
        if direction == M2S:
            parts.append(_decode_cmd(obj[6], head))
        else:
            parts.append(_decode_guide(obj[6], head))
    return Frame(direction, *head, tuple(parts), _decode_echo(obj[7]) if len(obj) == 8 else None)


def _decode_echo(body: object) -> Echo:
    if not isinstance(body, list) or len(body) != 3:
        raise WireError("echo must be [peer_time_ns, hold_ns, accepted_epoch]")
    accepted = None if body[2] is None else _int(body[2], "echo accepted_epoch", _U32)
    return Echo(_int(body[0], "echo time_ns", _U63), _int(body[1], "echo hold_ns", _U63), accepted)
