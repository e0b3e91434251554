"""The inbox's physical limits (issue 15 finding 4): a frame beyond them is refused and
counted before it moves the sequence guard or the receiver's energy account."""

import math
from dataclasses import replace

import msgpack
import pytest

from telehaptic.common.echoes import unheard_s
from telehaptic.common.inbox import FrameInbox, Limits
from telehaptic.common.wire import M2S, S2M, VERSION, CmdMsg, Echo, Frame, GuideMsg, WaveMsg, encode_frame
from telehaptic.configfile import load_config

CFG = load_config()
LIM = Limits.of(CFG)
DT_NS = 50_000_000


def _wave(seq, value, energy, epoch=5):
    t = seq * DT_NS
    return encode_frame(Frame(M2S, epoch, seq, seq, t, (WaveMsg(epoch, seq, seq, t, (value,), energy),)))


def _raw(seq, wave=None, second=None, epoch=5, t_ns=None):
    t_ns = seq * DT_NS if t_ns is None else t_ns
    return msgpack.packb([VERSION, epoch, seq, seq, t_ns, wave, second])  # float64: any value


def test_the_limits_follow_from_the_ports():
    # (b v_max + psi) / sqrt(2b) = (10 * 1.2 + 1) / sqrt(20), twice: 5.81; measured 1.39 at most
    assert LIM.wave_abs == pytest.approx(2 * 13 / math.sqrt(20))
    assert LIM.energy_rate_w == pytest.approx(LIM.wave_abs**2 / 2) and LIM.dt_s == 0.05
    assert LIM.omega_abs_radps == pytest.approx(10 * math.radians(300))


def test_beyond_the_limits_refused_before_the_guard_moves():
    inbox = FrameInbox(M2S, limits=LIM)
    e1 = 0.5 * 1.0 * 0.05
    assert inbox.take([_wave(1, 1.0, e1)], DT_NS)
    bad = [
        _raw(2**40, [[1e300], e1], t_ns=DT_NS),  # a wave no port produces, with a far-ahead seq
        _raw(2**40, [[1.0], 1e300], t_ns=DT_NS),  # an energy no sender can have put in
        _raw(2**40, [[1.0], -1.0], t_ns=DT_NS),
        _raw(2**40, None, 1e300, t_ns=DT_NS),  # a command beyond 10x the turn rate
    ]
    for i, data in enumerate(bad):
        assert inbox.take([data], 2 * DT_NS) == {}, i
    assert inbox.rejected == len(bad)
    got = inbox.take([_wave(2, 1.0, 2 * e1)], 2 * DT_NS)  # the real next frame: not stale
    assert got["m2s_wave"].energy_j == 2 * e1 and inbox.accepted == 2
    s2m = FrameInbox(S2M, limits=LIM)
    assert s2m.take([_raw(1, None, [0.0, 0, 0.5, 1.0, 1.0, 0.0, 1e300])], 0) == {}  # a 1e300 N force
    assert s2m.take([_raw(2, None, [0.0, 0, -0.5, 1.0, 1.0, 0.0, 0.0])], 0) == {}  # a negative cap
    assert s2m.rejected == 2


def test_the_energy_may_grow_only_as_fast_as_a_sender_can_put_it_in():
    inbox = FrameInbox(M2S, limits=LIM)
    assert inbox.take([_wave(1, 1.0, 0.025)], 0)
    per_s = LIM.energy_rate_w
    # 1 s later (an outage, say): up to a second's worth, and a tick's, more
    assert inbox.take([_wave(20, 1.0, 0.025 + per_s * 1.0)], 10**9)  # sent at 1 s: fresh
    assert not inbox.take([_wave(21, 1.0, 0.025 + per_s * 1.2 + 2 * per_s * LIM.dt_s)], 10**9)
    assert inbox.rejected == 1


def test_a_sender_older_than_the_receiver_is_credited_only_what_arrives():
    """The first sample of an epoch reports what its sender put in before this receiver
    saw it (another receiver, lost, or before it started): not credited here, and the
    growth is judged from there on."""
    inbox = FrameInbox(M2S, limits=LIM)
    got = inbox.take([_wave(10, 1.0, 30.0)], 0)  # 30 J reported: the master ran for a while
    assert got["m2s_wave"].energy_j == pytest.approx(0.5 * 1.0 * 0.05)  # the sample's own energy
    got = inbox.take([_wave(11, 1.0, 30.025)], DT_NS)
    assert got["m2s_wave"].energy_j == pytest.approx(0.05)
    # a restarted sender (a new epoch, its energy from 0 again): a fresh account
    got = inbox.take([_wave(20, 0.5, 0.5 * 0.25 * 0.05, epoch=6)], 2 * DT_NS)  # sent later
    assert got["m2s_wave"].energy_j == pytest.approx(0.5 * 0.25 * 0.05) and inbox.book.epoch == 6


def test_without_limits_the_inbox_checks_only_the_wire():
    inbox = FrameInbox(M2S)
    assert inbox.take([_raw(1, [[1e300], 1e300])], 0)["m2s_wave"].values == (1e300,)
    inbox2 = FrameInbox(S2M, limits=LIM)
    fine = encode_frame(Frame(S2M, 1, 1, 1, 0, (GuideMsg(1, 1, 1, 0, 0.3, 1, 0.5, 2.0, 3.0, 0.1, 0.8),)))
    assert inbox2.take([fine], 0)["s2m_guide"].force_s == pytest.approx(0.8)
    turn = encode_frame(Frame(M2S, 1, 1, 1, 0, (CmdMsg(1, 1, 1, 0, 9.2),)))  # the PD's largest ask, measured
    assert FrameInbox(M2S, limits=LIM).take([turn], 0)["m2s_cmd"].omega_radps == pytest.approx(9.2)


def test_a_frame_from_the_future_is_refused_and_cannot_take_the_epoch():
    """Finding 3: a fresh epoch stamped 2**63 - 1 ns was accepted, and every real frame after
    it refused as a replay. Ahead of the present (the receiver's clock shifted by the link's
    fastest arrival - send time) by more than transport.future_tolerance_s: refused."""
    delay = 200_000_000
    inbox = FrameInbox(M2S, limits=LIM)
    assert inbox.take([_wave(1, 1.0, 0.025)], DT_NS + delay)  # sent at 50 ms, here at 250 ms
    forged = [
        _raw(1, [[1.0], 0.05], epoch=99, t_ns=2**63 - 1),
        _raw(1, [[1.0], 0.05], epoch=99, t_ns=4 * DT_NS + 10**9),
    ]
    assert inbox.take(forged, 2 * DT_NS + delay) == {}
    assert inbox.rejected == inbox.future == 2
    assert inbox.take([_wave(2, 1.0, 0.05)], 2 * DT_NS + delay)  # the real sender goes on
    # within the tolerance (a delay that shrank, jitter): accepted, and the new fastest
    assert inbox.take([_wave(3, 1.0, 0.075)], 3 * DT_NS + delay - 300_000_000)
    assert inbox.lateness.least_ns == delay - 300_000_000
    # before any frame only the absurd is refused: an hour ahead of the receiver's clock
    fresh = FrameInbox(M2S, limits=LIM)
    assert fresh.take([_raw(1, [[1.0], 0.025], t_ns=2**63 - 1)], 0) == {} and fresh.future == 1
    assert fresh.take([_raw(1, [[1.0], 0.025], t_ns=10 * 10**9)], 0)  # a clock 10 s ahead: accepted


def test_a_sequence_pushed_ahead_is_refused_counted_and_said_once():
    """The blind epoch hijack: a frame in the sender's own epoch with a sequence of 2**40, the present time
    and in-range values was accepted, and every real frame after it refused as "not newer".
    A sequence further ahead than the sender could have counted since its last accepted
    frame (MAX_FRAMES_PER_S) is refused; the real sender goes on."""
    inbox = FrameInbox(M2S, limits=LIM)
    assert inbox.take([_wave(1, 1.0, 0.025)], DT_NS)
    pushed = [_raw(2**40, [[1.0], 0.05], t_ns=2 * DT_NS), _raw(1 + 500 + 65, [[1.0], 0.05], t_ns=2 * DT_NS)]
    assert inbox.take(pushed, 2 * DT_NS) == {}
    assert inbox.rejected == inbox.jumps == 2 and len(inbox.notes) == 1 and "jumped its sequence" in inbox.notes[0]
    assert inbox.take([_wave(2, 1.0, 0.05)], 2 * DT_NS)  # the real sender is not "old"
    # what a sender can count in 50 ms at the 10 kHz bound: 500 frames, and the slack
    assert inbox.take([_raw(2 + 500 + 64, [[1.0], 0.075], t_ns=3 * DT_NS)], 3 * DT_NS)
    assert inbox.jumps == 2


def test_lateness_counts_frames_later_than_the_fastest_by_the_watchdog():
    inbox = FrameInbox(M2S, limits=replace(LIM, max_age_ns=10**10))  # no age bound in the way
    inbox.take([_wave(1, 1.0, 0.025)], DT_NS + 200_000_000)
    inbox.take([_wave(2, 1.0, 0.05)], 2 * DT_NS + 900_000_000)  # 700 ms later than the fastest
    assert inbox.lateness.late == 1 and inbox.lateness.due_ns(2 * DT_NS) == 2 * DT_NS + 200_000_000


# --- the handshake and the peer's clock (issue 15 findings 3 and 8) -------------------------

S = 10**9
START = 100 * S  # the receiver's process started at 100 s on its own clock


def _framed(seq, t_ns, echo=None, epoch=5, omega=0.1):
    return encode_frame(Frame(M2S, epoch, seq, seq, t_ns, (CmdMsg(epoch, seq, seq, t_ns, omega),), echo))


def _shaking():
    return FrameInbox.since(M2S, START, LIM, handshake=True)


def test_a_new_epoch_is_accepted_only_with_an_echo_of_our_own_stamp():
    inbox = _shaking()
    skew = -10 * S  # the master's clock is 10 s behind ours
    assert not inbox.take([_framed(1, START + skew)], START + 10 * DT_NS)  # no echo yet: waits
    assert (inbox.unsynced, inbox.rejected) == (1, 0)  # the first handshake is no refusal
    assert inbox.echo(START + 11 * DT_NS) == Echo(START + skew, DT_NS, None)  # what we send back
    # a stamp of ours from before this process started: a captured frame replayed
    assert not inbox.take([_framed(2, START + skew, Echo(START - S, 0, None))], START + 12 * DT_NS)
    # ours, sent at START + 1 tick, held 20 ms by the master, back at START + 5 ticks
    echo = Echo(START + DT_NS, 20 * 10**6, None)
    got = inbox.take([_framed(3, START + skew + 3 * DT_NS, echo)], START + 5 * DT_NS)
    assert got["m2s_cmd"].omega_radps == pytest.approx(0.1)
    best = inbox.clock().best
    assert best.rtt_ns == 4 * DT_NS - 20 * 10**6 and best.offset_ns == pytest.approx(skew, abs=DT_NS)
    assert "behind this host's" in inbox.notes[0] and len(inbox.notes) == 1
    # from now on the offset ages its frames: one sent 1 s ago on its clock is refused as old
    assert inbox.take([_framed(4, START + skew + 6 * DT_NS)], START + 6 * DT_NS + 100 * 10**6)
    assert not inbox.take([_framed(5, START + skew + 7 * DT_NS)], START + 7 * DT_NS + S)
    assert inbox.old == 1 and "arrive 0.99 s old" in inbox.notes[-1]  # offset -10.01 s


def test_a_second_peer_is_refused_while_the_first_is_heard_and_a_restart_takes_over():
    inbox = _shaking()
    inbox.take([_framed(1, START + DT_NS, Echo(START, 0, None), epoch=5)], START + 2 * DT_NS)
    assert inbox.guard.epoch == 5
    rogue = _framed(1, START + 3 * DT_NS, Echo(START + DT_NS, 0, None), epoch=6)  # a valid echo, even
    assert not inbox.take([rogue], START + 3 * DT_NS)
    assert inbox.intruders == 1 and inbox.guard.epoch == 5 and "second master" in inbox.notes[-1]
    assert inbox.echo(START + 4 * DT_NS).time_ns == START + DT_NS  # still echoing the one in control
    later = START + 2 * DT_NS + LIM.presence_ns + DT_NS  # epoch 5 unheard for a lease: restarted
    assert inbox.take([_framed(2, later - DT_NS, Echo(later - 2 * DT_NS, 0, 5), epoch=6)], later)
    assert inbox.guard.epoch == 6 and inbox.peer_accepts == 5


def test_a_far_future_stamp_with_a_fresh_epoch_takes_nothing():
    inbox = _shaking()
    inbox.take([_framed(1, START + DT_NS, Echo(START, 0, None))], START + 2 * DT_NS)
    forged = _framed(1, 2**63 - 1, Echo(START + DT_NS, 0, None), epoch=7)
    assert not inbox.take([forged], START + 3 * DT_NS)
    assert inbox.future == 1 and 7 not in inbox.clocks
    assert inbox.take([_framed(2, START + 3 * DT_NS)], START + 4 * DT_NS)  # the real one goes on


def test_unheard_grows_when_the_peers_echoes_stay_on_an_old_stamp_of_ours():
    """The peer's frames arrive, but echo our frame of START + 1 tick only: ours no longer
    reach it (issue 16: three UDP sessions at once, 2 of 12). Beyond the round trip, how
    long it has not heard us is what the dialling role reopens on (Link.unstick)."""
    inbox = _shaking()
    assert unheard_s(inbox, START) is None  # no echo yet: nothing known
    ours = START + DT_NS
    inbox.take([_framed(1, START + 2 * DT_NS, Echo(ours, 0, 9))], START + 3 * DT_NS)  # rtt 2 ticks
    assert unheard_s(inbox, START + 3 * DT_NS) == pytest.approx(0.0)
    for seq in range(2, 6):  # a frame a second, each echoing the same old stamp, held ever longer
        hold = seq * S - 2 * DT_NS  # it heard ours a tick after we sent it
        inbox.take([_framed(seq, START + seq * S, Echo(ours, hold, 9))], START + seq * S + DT_NS)
    assert inbox.accepted == 5 and unheard_s(inbox, START + 5 * S + DT_NS) == pytest.approx(5.0 - 0.1)
    fresh = START + 5 * S + 2 * DT_NS  # it hears us again: the stamp moves on
    inbox.take([_framed(6, START + 6 * S, Echo(fresh, 0, 9))], fresh + 2 * DT_NS)
    assert unheard_s(inbox, fresh + 2 * DT_NS) == pytest.approx(0.0)
