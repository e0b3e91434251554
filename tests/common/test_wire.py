import math

import msgpack
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from telehaptic.common.errors import StaleMessage, WireError
from telehaptic.common.wire import MAX_MESSAGE_BYTES, VERSION, CmdMsg, GuideMsg, SeqGuard, WaveMsg, decode, encode

u32 = st.integers(0, 2**32 - 1)
u63 = st.integers(0, 2**63 - 1)
fin = st.floats(allow_nan=False, allow_infinity=False)
messages = st.one_of(
    st.builds(WaveMsg, u32, u63, u63, u63, st.lists(fin, min_size=1, max_size=8).map(tuple), fin),
    st.builds(CmdMsg, u32, u63, u63, u63, fin),
    st.builds(GuideMsg, u32, u63, u63, u63, fin, st.integers(0, 4), fin, fin, fin, fin, fin),
)


@given(msg=messages)
def test_round_trip(msg):
    data = encode(msg)
    assert len(data) <= MAX_MESSAGE_BYTES
    assert decode(data) == msg
    assert decode(data, type(msg)) == msg


def test_known_bytes_and_size():
    msg = WaveMsg(7, 1, 1, 50_000_000, (2.25,), 0.1265625)
    data = encode(msg)
    assert data == msgpack.packb([2, 1, 7, 1, 1, 50_000_000, [2.25], 0.1265625])
    assert len(data) == 30  # 6 header bytes, uint32 time, [float64], float64


V = VERSION  # the current protocol version


def _packed(*items):
    return msgpack.packb(list(items))


@pytest.mark.parametrize(
    "data, match",
    [
        (b"", "not msgpack"),
        (encode(CmdMsg(1, 2, 3, 4, 0.5))[:-3], "not msgpack"),  # truncated
        (b"\xc1", "not msgpack"),
        (encode(CmdMsg(1, 2, 3, 4, 0.5)) + b"\x00", "not msgpack"),  # trailing bytes
        (b"\x00" * (MAX_MESSAGE_BYTES + 1), "exceeds"),
        (_packed(1, 2, 1, 2, 3, 4, 0.5), "unsupported version"),
        (_packed(True, 2, 1, 2, 3, 4, 0.5), "unsupported version"),
        (_packed(V, 9, 1, 2, 3, 4, 0.5), "unknown message kind"),
        (_packed(V, 2, 1, 2, 3, 4, float("nan")), "finite"),
        (_packed(V, 2, 1, 2, 3, 4, float("inf")), "finite"),
        (_packed(V, 2, 1, 2, 3, 4, "0.5"), "number"),
        (_packed(V, 2, -1, 2, 3, 4, 0.5), "epoch"),
        (_packed(V, 2, 1, True, 3, 4, 0.5), "seq"),
        (_packed(V, 2, 2**32, 2, 3, 4, 0.5), "epoch"),
        (_packed(V, 1, 1, 2, 3, 4, [], 0.0), "wave body"),
        (_packed(V, 1, 1, 2, 3, 4, [0.0] * 9, 0.0), "wave body"),
        (_packed(V, 3, 1, 2, 3, 4, 0.0, 7, 0.0, 0.0, 0.0, 0.0, 0.0), "state"),
        (_packed(V, 3, 1, 2, 3, 4, 0.0, 1, 0.0, 0.0, 0.0, 0.0), "7 fields"),
        (msgpack.packb({"v": 1}), "not msgpack"),
        (msgpack.packb([1, 2, 3]), "not a message array"),
    ],
)
def test_rejects_hostile_input(data, match):
    with pytest.raises(WireError, match=match):
        decode(data)


def test_wrong_kind_for_stream():
    with pytest.raises(WireError, match="expected a WaveMsg"):
        decode(encode(CmdMsg(1, 2, 3, 4, 0.5)), WaveMsg)


@settings(max_examples=500)
@given(data=st.binary(max_size=400))
def test_arbitrary_bytes_only_raise_wire_error(data):
    try:
        msg = decode(data)
    except WireError:
        return
    assert decode(encode(msg)) == msg and all(math.isfinite(v) for v in getattr(msg, "values", ()))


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
    )
)
def test_arbitrary_structures_only_raise_wire_error(data):
    try:
        raw = msgpack.packb(data)
    except (OverflowError, ValueError):
        return
    try:
        decode(raw)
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
