"""The wave's playout (common/playout.py): a jittered link played as a constant delay, and a
withheld tick credited only once a later frame proves it."""

from hypothesis import given
from hypothesis import strategies as st

from telehaptic.common.playout import Arrival, Playout, margin_ticks
from telehaptic.common.wire import WaveMsg


def _wave(tick, epoch=7):
    return WaveMsg(epoch, tick + 1, tick, tick * 50_000_000, (0.1 * tick,), 0.01 * tick)


def _frame(tick, wave=True, gap=False, epoch=7):
    return Arrival(epoch, tick, gap, _wave(tick, epoch) if wave else None)


def _run(buf, arrivals, ticks):
    """Play `arrivals` ({receiver tick: [Arrival]}) for `ticks` receiver ticks: per tick the
    sample's sender tick (None: none) and the ticks proven then."""
    out = []
    for k in range(ticks):
        for got in arrivals.get(k, []):
            buf = buf.arrive(got, k)
        msg, proven, buf = buf.release(k)
        out.append((None if msg is None else msg.tick, proven))
    return out, buf


@given(st.lists(st.integers(0, 2), min_size=5, max_size=40), st.integers(1, 3))
def test_jitter_within_the_margin_plays_each_sample_a_constant_delay_after_it_was_sent(jitters, margin):
    """Sender tick s arrives at 4 + s + jitter (at most `margin` ticks), in order (a frame
    held back holds back those after it, so they bunch): each is played exactly at
    4 + s + offset, one a tick, none late, none dropped."""
    jitters = [min(j, margin) for j in jitters]
    jitters[0] = 0  # the first sample is the fastest: the offset is taken from it
    arrivals, at = {}, 0
    for s, j in enumerate(jitters):
        at = max(at, 4 + s + j)
        arrivals.setdefault(at, []).append(_frame(s))
    played_at, buf = _run(Playout(margin, 8), arrivals, 4 + len(jitters) + 2 * margin + 2)
    ticks = [(k, s) for k, (s, _) in enumerate(played_at) if s is not None]
    assert [s for _, s in ticks] == list(range(len(jitters)))
    assert {k - s for k, s in ticks} == {4 + margin}
    assert (buf.late, buf.bunched, buf.credited) == (0, 0, 0)


def test_a_withheld_tick_is_credited_once_a_later_frame_proves_it():
    """Samples at sender ticks 0 and 5, heartbeats (no wave) at 2 and 4: ticks 1-4 were
    withheld. Each is credited when the frame after it has arrived, and only then."""
    arrivals = {4: [_frame(0)], 6: [_frame(2, wave=False)], 8: [_frame(4, wave=False)], 9: [_frame(5)]}
    played_at, buf = _run(Playout(1, 8), arrivals, 12)
    assert [s for s, _ in played_at] == [None] * 5 + [0] + [None] * 4 + [5, None]
    # tick 6 plays sender tick 1 (frame 2 here since 6: proven at once), 7 plays 2 (proven),
    # 8 plays 3 (frame 4 arrived at 8: proven), 9 plays 4 (proven), 10 plays 5 (the sample)
    assert [p for _, p in played_at] == [0] * 6 + [1, 1, 1, 1, 0, 0]
    assert buf.credited == 4 and buf.settled_tick == 5


def test_a_tick_with_no_proof_yet_waits_and_a_gap_forfeits_it_until_a_sample_anchors_again():
    """Nothing after sender tick 0 until a frame of tick 6 that follows a lost frame: ticks
    1-5 were played uncredited, and are never credited. Nor is 6, proven withheld by its
    frame: the lost frame may have held a sample, and the sender's band withheld 6 about
    it, not about sample 0 held here (a UDP session at 1 % loss went to -0.008 J so). The
    sample of tick 8 covers 7 and anchors the hold again: 9 and 10 are credited."""
    arrivals = {
        4: [_frame(0)],
        12: [_frame(6, wave=False, gap=True)],
        13: [_frame(7, wave=False), _frame(8)],
        14: [_frame(9, wave=False)],
        15: [_frame(10, wave=False)],
    }
    played_at, buf = _run(Playout(1, 8), arrivals, 16)
    assert sum(p for _, p in played_at[:14]) == 0  # nothing credited before tick 8's sample played
    assert played_at[13] == (8, 0)  # sender tick 8 plays at receiver tick 13 (offset 5)
    assert [p for _, p in played_at[14:]] == [1, 1]  # 9 and 10, proven by their frames
    assert buf.forfeited == 6 and buf.credited == 2 and buf.gap_tick is None


def test_a_sample_from_before_the_gap_does_not_anchor_the_hold():
    """Sample 0 still queued when the frame of tick 4 comes after a lost one: playing 0 does
    not end the gap's hold on credit (the lost frame may have held a newer sample)."""
    arrivals = {4: [_frame(0), _frame(4, wave=False, gap=True)], 5: [_frame(5, wave=False)]}
    played_at, buf = _run(Playout(1, 8), arrivals, 12)
    assert played_at[5] == (0, 0) and sum(p for _, p in played_at) == 0
    assert buf.credited == 0 and buf.gap_tick == 4


def test_a_stalled_sender_is_credited_nothing_for_the_time_it_did_not_run():
    """A sender stopped for 40 ticks, then on again: its ticks go on from where they were, so
    its frames are late. The receiver credits only the ticks the sender ran."""
    arrivals = {4: [_frame(0)], 5: [_frame(1, wave=False)]}
    arrivals[46] = [_frame(2, wave=False)]  # the sender's tick 2, 40 ticks late
    arrivals[47] = [_frame(3)]
    played_at, buf = _run(Playout(1, 8), arrivals, 52)
    assert buf.credited == 2  # ticks 1 and 2, never the 40 it was stopped
    assert buf.late == 1 and [s for s, _ in played_at].count(3) == 1


def test_a_late_sample_takes_the_offset_anew_with_a_wider_margin():
    buf = Playout(1, 3).arrive(_frame(0), 4)  # due at 5
    msg, _, buf = buf.release(5)
    assert msg is not None and msg.tick == 0
    buf = buf.arrive(_frame(1), 8)  # was due at 6: late; now 8 + the margin, 2
    assert (buf.late, buf.margin_ticks) == (1, 2)
    assert buf.release(9)[0] is None
    msg, _, buf = buf.release(10)
    assert msg is not None and msg.tick == 1
    buf = buf.arrive(_frame(2), 10)  # on the new offset: due at 11, with two ticks to spare
    assert buf.release(10)[0] is None and buf.release(11)[0] is not None
    for k in range(3, 20):  # more lateness widens the margin up to its bound only
        buf = buf.arrive(_frame(k), 100 * k)
    assert buf.margin_ticks == buf.max_margin_ticks == 3


def test_ticks_played_again_after_a_late_sample_are_credited_once():
    """Heartbeats every tick (each proves its tick at once), then one frame late by 3 ticks:
    the offset moves later and sender ticks are played a second time; none is credited twice."""
    arrivals = {4 + s: [_frame(s, wave=s == 0)] for s in range(6)}
    arrivals[13] = [_frame(6)]  # due at 11
    arrivals.update({14 + i: [_frame(7 + i, wave=False)] for i in range(6)})
    _, buf = _run(Playout(1, 3), arrivals, 24)
    assert buf.late == 1
    assert buf.credited == 5 + 6  # ticks 1-5 and 7-12, each once


def test_a_delay_stepped_down_moves_the_offset_earlier_once_nothing_is_queued():
    buf = Playout(1, 3).arrive(_frame(0), 20)  # 20 ticks of delay: due at 21
    _, _, buf = buf.release(21)
    buf = buf.arrive(_frame(10), 14)  # now 4 ticks (was due at 31): more than the margin early, nothing queued
    assert buf.release(14)[0] is None
    msg, _, _ = buf.release(15)
    assert msg is not None and msg.tick == 10 and buf.late == 0


def test_a_restarted_sender_counts_its_ticks_anew():
    buf = Playout(1, 3).arrive(_frame(500), 504)
    buf = buf.arrive(_frame(0, epoch=8), 510)  # a new epoch's tick 0
    msg, _, buf = buf.release(511)
    assert msg is not None and (msg.epoch, msg.tick) == (8, 0)
    assert buf.late == 0 and buf.seen_tick == 0


def test_the_margin_is_whole_ticks_and_at_least_one():
    assert margin_ticks(0.01, 20.0) == 1
    assert margin_ticks(0.01, 1000.0) == 10
    assert margin_ticks(0.07, 20.0) == 2
    assert margin_ticks(0.0001, 20.0) == 1
