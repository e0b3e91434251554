import math

import msgpack
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from telehaptic.common.errors import StaleMessage, WireError
from telehaptic.common.sequence import SeqGuard
from telehaptic.common.wire import (
    M2S,
    MAX_MESSAGE_BYTES,
    S2M,
    VERSION,
    CmdMsg,
    Echo,
    Frame,
    GuideMsg,
    WaveMsg,
    decode_frame,
    encode_frame,
    part_bytes,
    part_sizes,
    sample32,
)

u32 = st.integers(0, 2**32 - 1)
u63 = st.integers(0, 2**63 - 1)
fin = st.floats(allow_nan=False, allow_infinity=False)  # the energy: 64 bits
fin32 = st.floats(allow_nan=False, allow_infinity=False, width=32)  # every value: 32 bits
values = st.lists(fin32, min_size=1, max_size=8).map(tuple)


@st.composite
def frames(draw):
    """A frame of either direction with any of its parts (the parts share its header)."""
    direction = draw(st.sampled_from((M2S, S2M)))
    head = (draw(u32), draw(u63), draw(u63), draw(u63))
    parts = []
    if draw(st.booleans()):  # ref_tick with deadband.predict "echo" (protocol 8)
        parts.append(WaveMsg(*head, draw(values), draw(fin), draw(st.none() | u63)))
    if draw(st.booleans()):
        if direction == M2S:  # omega_m, or with operator.heading "local" the heading offset, or let go
            if draw(st.booleans()):
                offset = draw(st.none() | fin32)
                parts.append(CmdMsg(*head, 0.0 if offset is not None else draw(fin32), offset))
            else:
                parts.append(CmdMsg(*head, 0.0, None, True))
        else:  # cmd_tick with operator.heading "predicted"
            body = (draw(fin32), draw(st.integers(0, 4)), *(draw(fin32) for _ in range(5)))
            parts.append(GuideMsg(*head, *body, draw(st.none() | u63)))
    return Frame(direction, *head, tuple(parts))


@given(frame=frames())
def test_round_trip(frame):
    data = encode_frame(frame)
    assert len(data) <= MAX_MESSAGE_BYTES
    assert decode_frame(data, frame.direction) == frame


@given(frame=frames(), echo=st.none() | st.builds(Echo, u63, u63, st.none() | u32))
def test_part_sizes_read_from_the_layout_are_the_parts_bytes(frame, echo):
    """The telemetry counts a stream's bytes from the frame's layout (part_sizes), not by
    decoding it: the same count as part_bytes of each decoded part, nil where a part is absent."""
    data = encode_frame(Frame(frame.direction, frame.epoch, frame.seq, frame.tick, frame.time_ns, frame.parts, echo))
    wave = frame.part(WaveMsg)
    other = frame.part(CmdMsg) or frame.part(GuideMsg)
    assert part_sizes(data) == (
        None if wave is None else part_bytes(wave),
        None if other is None else part_bytes(other),
    )


def test_known_bytes_and_size():
    wave = WaveMsg(7, 1, 1, 50_000_000, (2.25,), 0.1265625)
    cmd = CmdMsg(7, 1, 1, 50_000_000, 0.5)
    data = encode_frame(Frame(M2S, 7, 1, 1, 50_000_000, (wave, cmd)))
    f32, f64 = msgpack.Packer(use_single_float=True), msgpack.Packer()
    assert data == b"\x97" + f64.pack(VERSION) + b"".join(map(f64.pack, (7, 1, 1, 50_000_000))) + (
        b"\x92" + f32.pack([2.25]) + f64.pack(0.1265625) + f32.pack(0.5)
    )
    assert len(data) == 31  # header 10 bytes (uint32 time), [[float32], float64] 16, float32 5
    assert part_bytes(wave) == 16 and part_bytes(cmd) == 5
    heartbeat = encode_frame(Frame(M2S, 7, 2, 2, 100_000_000, (CmdMsg(7, 2, 2, 100_000_000, 0.5),)))
    assert len(heartbeat) == 16  # header, nil for the wave, the cmd
    assert part_bytes(CmdMsg(7, 2, 2, 100_000_000, 0.0, None, True)) == 1  # let go: msgpack false
    guide = GuideMsg(7, 2, 2, 100_000_000, 0.1, 0, 0.5, 1.0, 2.0, 0.3, 0.2)
    assert part_bytes(guide) == 1 + 6 * 5 + 1  # six float32 and the state


def test_an_echo_makes_an_8_array_and_comes_back():
    """Protocol 5: a frame may carry the echo of the peer's newest frame (common/clock.py)."""
    echo = Echo(1_797_000_000_000_000_000, 12_000_000, 0xDEADBEEF)
    frame = Frame(S2M, 7, 3, 3, 150_000_000, (), echo)
    data = encode_frame(frame)
    assert data[0] == 0x98 and decode_frame(data, S2M) == frame
    assert len(data) - len(encode_frame(Frame(S2M, 7, 3, 3, 150_000_000))) == 1 + 9 + 5 + 5
    none_yet = Frame(M2S, 7, 3, 3, 150_000_000, (), Echo(5, 0, None))
    assert decode_frame(encode_frame(none_yet), M2S) == none_yet
    for bad in ([5, 0], [5, -1, None], [5, 0, 2**32], "x"):
        with pytest.raises(WireError):
            decode_frame(msgpack.packb([VERSION, 7, 3, 3, 5, None, None, bad]), M2S)


def test_a_wave_with_its_reference_tick_makes_a_3_array():
    """Protocol 8: with deadband.predict "echo" the backward sample names the master tick the
    slave's forward stream had reached (common/echo.py); without it the part is unchanged."""
    plain = WaveMsg(7, 1, 1, 5, (0.5,), 0.25)
    echo = WaveMsg(7, 1, 1, 5, (0.5,), 0.25, 1234)
    assert part_bytes(echo) == part_bytes(plain) + 3  # uint16 1234
    data = encode_frame(Frame(S2M, 7, 1, 1, 5, (echo,)))
    assert decode_frame(data, S2M).part(WaveMsg) == echo
    for bad in (-1, True, 2**63, 0.5, None):
        with pytest.raises(WireError, match="ref_tick"):
            decode_frame(_packed(V, 7, 1, 1, 5, [[0.5], 0.25, bad], None), S2M)
    with pytest.raises(WireError, match="wave must be"):
        decode_frame(_packed(V, 7, 1, 1, 5, [[0.5], 0.25, 1, 2], None), S2M)


def test_values_travel_as_32_bits_and_the_energy_as_64():
    """Section 5-1-1 counts a sample as 32 bits; the running energy keeps 64 (the receiver's
    passivity check compares it with its own sum)."""
    wave = WaveMsg(7, 1, 1, 5, (0.1,), 0.1)
    got = decode_frame(encode_frame(Frame(M2S, 7, 1, 1, 5, (wave,))), M2S).part(WaveMsg)
    assert got is not None and got.values == (sample32(0.1),) != (0.1,) and got.energy_j == 0.1
    assert sample32(sample32(0.1)) == sample32(0.1)  # what the encoders emit travels exactly
    with pytest.raises(ValueError, match="32-bit"):
        encode_frame(Frame(M2S, 7, 1, 1, 5, (WaveMsg(7, 1, 1, 5, (1e300,), 0.0),)))


def test_a_frame_carries_only_its_direction_s_parts():
    guide = GuideMsg(1, 2, 3, 4, 0.0, 0, 0.5, 1.0, 1.0, 0.0, 0.0)
    with pytest.raises(ValueError, match="carries no GuideMsg"):
        encode_frame(Frame(M2S, 1, 2, 3, 4, (guide,)))
    s2m = encode_frame(Frame(S2M, 1, 2, 3, 4, (guide,)))
    with pytest.raises(WireError, match="cmd must be omega_radps or"):
        decode_frame(s2m, M2S)  # a guide where m2s has its cmd


V = VERSION  # the current protocol version


def _packed(*items):
    return msgpack.packb(list(items))


_CMD = encode_frame(Frame(M2S, 1, 2, 3, 4, (CmdMsg(1, 2, 3, 4, 0.5),)))


@pytest.mark.parametrize(
    "data, direction, match",
    [
        (b"", M2S, "not msgpack"),
        (_CMD[:-3], M2S, "not msgpack"),  # truncated
        (b"\xc1", M2S, "not msgpack"),
        (_CMD + b"\x00", M2S, "not msgpack"),  # trailing bytes
        (b"\x00" * (MAX_MESSAGE_BYTES + 1), M2S, "exceeds"),
        (_packed(2, 1, 2, 3, 4, None, 0.5), M2S, "unsupported version"),
        (_packed(True, 1, 2, 3, 4, None, 0.5), M2S, "unsupported version"),
        (_packed(V, 1, 2, 3, 4, None, float("nan")), M2S, "finite"),
        (_packed(V, 1, 2, 3, 4, None, float("inf")), M2S, "finite"),
        (_packed(V, 1, 2, 3, 4, None, "0.5"), M2S, "number"),
        (_packed(V, 1, 2, 3, 4, None, True), M2S, "number"),  # only false means "let go"
        (_packed(V, -1, 2, 3, 4, None, 0.5), M2S, "epoch"),
        (_packed(V, 1, True, 3, 4, None, 0.5), M2S, "seq"),
        (_packed(V, 2**32, 2, 3, 4, None, 0.5), M2S, "epoch"),
        (_packed(V, 1, 2, 3, 4, [[], 0.0], None), M2S, "1 to 8 values"),
        (_packed(V, 1, 2, 3, 4, [[0.0] * 9, 0.0], None), M2S, "1 to 8 values"),
        (_packed(V, 1, 2, 3, 4, [0.0, 0.0], None), M2S, "wave must be"),
        (_packed(V, 1, 2, 3, 4, None, [0.0, 7, 0.0, 0.0, 0.0, 0.0, 0.0]), S2M, "state"),
        (_packed(V, 1, 2, 3, 4, None, [0.0, 1, 0.0, 0.0, 0.0, 0.0]), S2M, "7 fields"),
        (_packed(V, 1, 2, 3, 4, None, 0.5), S2M, "7 fields"),  # a cmd where s2m has its guide
        (msgpack.packb({"v": 1}), M2S, "not msgpack"),
        (msgpack.packb([1, 2, 3]), M2S, "not a frame array"),
    ],
)
def test_rejects_hostile_input(data, direction, match):
    with pytest.raises(WireError, match=match):
        decode_frame(data, direction)


@settings(max_examples=500)
@given(data=st.binary(max_size=400), direction=st.sampled_from((M2S, S2M)))
def test_arbitrary_bytes_only_raise_wire_error(data, direction):
    try:
        frame = decode_frame(data, direction)
    except WireError:
        return
    assert decode_frame(encode_frame(frame), direction) == frame
    assert all(math.isfinite(v) for m in frame.parts for v in getattr(m, "values", ()))


@given(
    data=st.lists(
        st.one_of(
            st.integers(-(2**70), 2**70),
            st.floats(),
            st.booleans(),
            st.none(),
            st.text(max_size=5),
            st.lists(st.floats(), max_size=10),
        ),
        max_size=14,
    ),
    direction=st.sampled_from((M2S, S2M)),
)
def test_arbitrary_structures_only_raise_wire_error(data, direction):
    try:
        raw = msgpack.packb(data)
    except (OverflowError, ValueError):
        return
    try:
        decode_frame(raw, direction)
    except WireError:
        pass


def test_seq_guard_drops_stale_and_replayed():
    g = SeqGuard()
    g = g.accept(CmdMsg(5, 1, 1, 10, 0.0))
    g = g.accept(CmdMsg(5, 3, 3, 30, 0.0))  # gaps are fine (loss)
    with pytest.raises(StaleMessage):
        g.accept(CmdMsg(5, 3, 3, 30, 0.0))  # replay
    with pytest.raises(StaleMessage):
        g.accept(CmdMsg(5, 2, 2, 20, 0.0))  # out of order
    with pytest.raises(StaleMessage, match="replay"):
        g.accept(CmdMsg(4, 99, 99, 25, 0.0))  # an older run's message, replayed
    g = g.accept(CmdMsg(6, 0, 0, 40, 0.0))  # the peer restarted
    assert g.epoch == 6
    with pytest.raises(StaleMessage, match="replay"):
        g.accept(CmdMsg(5, 4, 4, 35, 0.0))  # the old run cannot come back
    with pytest.raises(StaleMessage, match="before"):
        SeqGuard(min_time_ns=100).accept(CmdMsg(5, 9, 9, 99, 0.0))
    assert issubclass(StaleMessage, WireError)
