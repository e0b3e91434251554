"""The wave's playout (common/playout.py): an ordered link with jitter played as a constant delay."""

from hypothesis import given
from hypothesis import strategies as st

from telehaptic.common.playout import Playout, margin_ticks, played
from telehaptic.common.ports import FrameInbox
from telehaptic.common.wire import M2S, WaveMsg


def _msg(tick, epoch=7):
    return WaveMsg(epoch, tick + 1, tick, tick * 50_000_000, (0.1 * tick,), 0.01 * tick)


def _run(buf, arrivals, ticks):
    """Play `arrivals` ({receiver tick: [sender ticks]}) for `ticks` receiver ticks: what each played."""
    out = []
    for k in range(ticks):
        for s in arrivals.get(k, []):
            buf = buf.arrive(_msg(s), k)
        msg, buf = buf.release(k)
        out.append(None if msg is None else msg.tick)
    return out, buf


@given(st.lists(st.integers(0, 2), min_size=5, max_size=40), st.integers(1, 3))
def test_jitter_within_the_margin_plays_each_sample_a_constant_delay_after_it_was_sent(jitters, margin):
    """Sender tick s arrives at 4 + s + jitter (at most `margin` ticks), in order (TCP: a frame
    held back holds back those after it, so they bunch): each is played exactly at
    4 + s + offset, one a tick, none late, none dropped."""
    jitters = [min(j, margin) for j in jitters]
    jitters[0] = 0  # the first sample is the fastest: the offset is taken from it
    arrivals, at = {}, 0
    for s, j in enumerate(jitters):
        at = max(at, 4 + s + j)
        arrivals.setdefault(at, []).append(s)
    played_at, buf = _run(Playout(margin, 8), arrivals, 4 + len(jitters) + 2 * margin + 2)
    ticks = [(k, s) for k, s in enumerate(played_at) if s is not None]
    assert [s for _, s in ticks] == list(range(len(jitters)))
    assert {k - s for k, s in ticks} == {4 + margin}
    assert (buf.late, buf.bunched) == (0, 0)


def test_withheld_samples_leave_their_ticks_empty():
    """A deadband's sparse samples: played at their own ticks, nothing in between."""
    arrivals = {4: [0], 9: [5], 11: [6]}  # 6 a tick later than 0 and 5 were: jitter
    played_at, buf = _run(Playout(1, 8), arrivals, 14)
    assert played_at == [None] * 5 + [0] + [None] * 4 + [5, 6] + [None] * 2
    assert buf.late == 0


def test_a_late_sample_takes_the_offset_anew_with_a_wider_margin():
    buf = Playout(1, 3).arrive(_msg(0), 4)  # due at 5
    msg, buf = buf.release(5)
    assert msg is not None and msg.tick == 0
    buf = buf.arrive(_msg(1), 8)  # was due at 6: late; now 8 + the margin, 2
    assert (buf.late, buf.margin_ticks) == (1, 2)
    assert buf.release(9)[0] is None
    msg, buf = buf.release(10)
    assert msg is not None and msg.tick == 1
    buf = buf.arrive(_msg(2), 10)  # on the new offset: due at 11, with two ticks to spare
    assert buf.release(10)[0] is None and buf.release(11)[0] is not None
    for k in range(3, 20):  # more lateness widens the margin up to its bound only
        buf = buf.arrive(_msg(k), 100 * k)
    assert buf.margin_ticks == buf.max_margin_ticks == 3


def test_a_delay_stepped_down_moves_the_offset_earlier_once_nothing_is_queued():
    buf = Playout(1, 3).arrive(_msg(0), 20)  # 20 ticks of delay: due at 21
    _, buf = buf.release(21)
    buf = buf.arrive(_msg(10), 14)  # now 4 ticks (was due at 31): more than the margin early, nothing queued
    assert buf.release(14)[0] is None
    msg, _ = buf.release(15)
    assert msg is not None and msg.tick == 10 and buf.late == 0


def test_a_restarted_sender_counts_its_ticks_anew():
    buf = Playout(1, 3).arrive(_msg(500), 504)
    buf = buf.arrive(_msg(0, epoch=8), 510)  # a new epoch's tick 0
    msg, buf = buf.release(511)
    assert msg is not None and (msg.epoch, msg.tick) == (8, 0)
    assert buf.late == 0


def test_a_gap_in_the_frames_ends_the_playout_and_plays_what_it_held():
    inbox = FrameInbox(M2S)
    buf = Playout(1, 3)
    inbox.waves = [_msg(0)]
    msg, buf, ended = played(buf, inbox, inbox.waves[-1], 4)
    assert (msg, ended) == (None, False) and buf is not None
    inbox.waves, inbox.gaps = [_msg(3)], 1
    msg, buf, ended = played(buf, inbox, inbox.waves[-1], 5)
    assert ended and msg is not None and msg.tick == 3  # the newest held, at once
    assert buf is not None and buf.ended and inbox.notes and "credits no withheld" in inbox.notes[0]
    inbox.waves = [_msg(4)]
    msg, buf, ended = played(buf, inbox, inbox.waves[-1], 6)  # from then on: the newest arrived
    assert msg is not None and msg.tick == 4 and not ended


def test_the_margin_is_whole_ticks_and_at_least_one():
    assert margin_ticks(0.01, 20.0) == 1
    assert margin_ticks(0.01, 1000.0) == 10
    assert margin_ticks(0.07, 20.0) == 2
    assert margin_ticks(0.0001, 20.0) == 1
