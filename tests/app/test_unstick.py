"""The dialling role's new Zenoh session (telehaptic.link.transport.Link.unstick), on loopback,
at the start when no frame of the peer came (never over QUIC, whose slow dials it cut), and over
plain UDP also after the start when the peer's frames stopped (a 1 s UDP session with jitter and
loss lost its s2m direction for good after one frame); over TCP a quiet peer after the start is
an outage for the watchdogs, and the transport is kept."""

import contextlib
import socket
import time

import pytest
import zenoh

from telehaptic.configfile import load_config
from telehaptic.link.transport import Link
from telehaptic.link.zenoh_config import zenoh_config


def _free_port(kind: int) -> int:
    with socket.socket(socket.AF_INET, kind) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture
def dialler(request):
    proto = request.param
    kind = socket.SOCK_DGRAM if proto == "udp" else socket.SOCK_STREAM
    cfg = load_config()
    link = Link("unstick-test", "master", [], [f"{proto}/127.0.0.1:{_free_port(kind)}"], cfg.transport)
    link.start_timeout_s = 1.0
    yield link
    link.close()


@contextlib.contextmanager
def _answered(proto: str):
    """A dialler whose dial a listener answers (a Zenoh session of no role: Zenoh connects,
    and no peer of the session is ever there), and that listener."""
    port = _free_port(socket.SOCK_DGRAM if proto == "udp" else socket.SOCK_STREAM)
    cfg = load_config()
    listener = zenoh.open(zenoh_config([f"{proto}/127.0.0.1:{port}"], [], cfg.transport))
    link = Link("unstick-test", "master", [], [f"{proto}/127.0.0.1:{port}"], cfg.transport)
    link.start_timeout_s = 1.0
    try:
        deadline = time.monotonic() + 10.0
        while not link.connected() and time.monotonic() < deadline:
            time.sleep(0.05)
        assert link.connected()
        yield link, listener
    finally:
        link.close()
        listener.close()  # a second close of a closed session does nothing


@pytest.fixture
def answered(request):
    with _answered(request.param) as (link, _):
        yield link


@pytest.mark.parametrize("dialler", ["udp"], indirect=True)
def test_over_udp_a_peer_quiet_for_the_start_timeout_gets_a_new_session(dialler):
    dialler.unstick(100.0, True, 0.5)
    assert dialler.reopened == 0  # frames came half a second ago: running
    assert dialler.unstick(100.0, True, 1.5) == "quiet"
    assert dialler.reopened == 1  # quiet for longer than the start timeout: at once
    dialler.unstick(100.5, True, 2.0)
    assert dialler.reopened == 1  # the new transport gets its own start timeout
    dialler.unstick(101.0, True, 2.5)
    assert dialler.reopened == 2
    dialler.unstick(101.1, True, 0.0)  # a frame again: the clock is reset
    dialler.unstick(101.2, True, 0.9)
    assert dialler.reopened == 2


@pytest.mark.parametrize("answered", ["udp"], indirect=True)
def test_over_udp_a_start_without_a_frame_gets_a_new_session(answered):
    answered.unstick(200.0, False)
    assert answered.reopened == 0  # just connected
    assert answered.unstick(201.5, False) == "start"
    assert answered.reopened == 1  # connected, and no frame since: stuck


@pytest.mark.parametrize("answered", ["tcp"], indirect=True)
def test_over_tcp_only_the_start_is_unstuck(answered):
    answered.unstick(100.0, True, 50.0)
    answered.unstick(105.0, True, 55.0)
    assert answered.reopened == 0  # started, then an outage: the watchdogs', not a new transport
    answered.unstick(200.0, False)
    assert answered.unstick(201.5, False) == "start"
    assert answered.reopened == 1  # connected, and no frame since: stuck


@pytest.mark.parametrize("dialler", ["tcp", "udp"], indirect=True)
def test_a_dial_nothing_has_answered_yet_is_not_cut(dialler):
    """A slow handshake (a relay at 200 ms under TLS, a loaded machine) is Zenoh's to finish
    or dial again: a new session would only start the same dial anew."""
    for now_s in (200.0, 201.5, 205.0, 230.0):
        assert dialler.unstick(now_s, False) is None
    assert dialler.reopened == 0


@pytest.mark.parametrize("dialler", ["udp"], indirect=True)
def test_over_udp_a_peer_that_has_not_heard_us_for_twice_the_start_timeout_gets_a_new_session(dialler):
    """Its frames arrive (quiet 0.1 s), but its echoes say ours have not reached it."""
    dialler.unstick(100.0, True, 0.1, 1.5)
    assert dialler.reopened == 0  # an echo rides once a second: 1.5 s is no sign yet
    assert dialler.unstick(100.0, True, 0.1, 2.0) == "unheard"
    assert dialler.reopened == 1  # twice the start timeout: at once
    dialler.unstick(100.5, True, 0.1, 2.5)
    assert dialler.reopened == 1  # the new transport gets its own start timeout
    dialler.unstick(101.0, True, 0.1, 3.0)
    assert dialler.reopened == 2
    dialler.unstick(101.1, True, 0.1, 0.0)  # it hears us again
    dialler.unstick(103.0, True, 0.1, 0.5)
    assert dialler.reopened == 2


@pytest.mark.parametrize("dialler", ["tcp"], indirect=True)
def test_over_tcp_an_unheard_direction_is_an_outage_not_a_new_session(dialler):
    dialler.unstick(100.0, True, 0.1, 50.0)
    dialler.unstick(105.0, True, 0.1, 55.0)
    assert dialler.reopened == 0


@pytest.fixture
def udp_pair(request):
    """A slave listening and a master dialling it over UDP on loopback, each having seen the
    other's liveliness."""
    cfg = load_config()
    port = _free_port(socket.SOCK_DGRAM)
    slave = Link(request.node.name, "slave", [f"udp/127.0.0.1:{port}"], [], cfg.transport)
    master = Link(request.node.name, "master", [], [f"udp/127.0.0.1:{port}"], cfg.transport)
    try:
        assert slave.peer_alive.wait(10.0) and master.peer_alive.wait(10.0)
        yield slave, master
    finally:
        master.close()
        slave.close()


def _frames_reach(slave, master, tries=40):
    """Whether a master frame sent now reaches the slave's inbox within a second or so."""
    import time

    from telehaptic.common.ports import M2S_FRAME

    for _ in range(tries):
        master.send(M2S_FRAME, b"frame")
        time.sleep(0.025)
        if slave.drain(M2S_FRAME):
            return True
    return False


def test_over_udp_a_lost_subscription_is_declared_again_and_the_frames_come_back(udp_pair):
    """Link.resubscribe (issue 16): a subscription the peer does not know routes nothing, on
    a transport that is otherwise fine; declared again, the peer's frames reach us again.
    The loss is made by hand here: the slave's subscription is withdrawn under it."""
    import time

    from telehaptic.common.ports import M2S_FRAME

    slave, master = udp_pair
    slave.start_timeout_s = 1.0
    assert _frames_reach(slave, master)
    slave._rings[M2S_FRAME].undeclare()  # as if its declaration had been lost on the way
    slave._rings[M2S_FRAME] = slave.z.declare_subscriber("telehaptic/elsewhere/m2s/frame")
    assert not _frames_reach(slave, master, tries=20)
    now = time.monotonic()
    assert not slave.resubscribe(now, 0.5)  # quiet for less than the start timeout: not yet
    assert slave.resubscribe(now, 1.5) and slave.resubscribed == 1
    assert _frames_reach(slave, master)
    assert not slave.resubscribe(now + 0.5, 2.0)  # at most once per start timeout
    assert slave.resubscribe(now + 1.0, 2.5) and slave.resubscribed == 2


@pytest.mark.parametrize("dialler", ["tcp"], indirect=True)
def test_over_tcp_a_quiet_peer_is_not_resubscribed(dialler):
    """TCP loses nothing so: a quiet peer is an outage, the watchdogs'."""
    assert not dialler.resubscribe(100.0, 50.0) and dialler.resubscribed == 0


def test_over_udp_a_publisher_that_matches_nothing_is_declared_again_and_the_frames_go(udp_pair):
    """Link.rematch (issue 16): a publisher that never learnt the peer's subscription (its
    interest or the answer lost on the way) routes nothing; declared again, it asks anew and
    the frames reach the peer. The loss is made by hand: the master's publisher is swapped
    for one on a key no one subscribes to, as if it had never heard of the slave's."""
    import time

    from telehaptic.common.ports import M2S_FRAME

    slave, master = udp_pair
    master.rematch_after_s = 1.0
    assert _frames_reach(slave, master)
    t = time.monotonic()
    assert not master.rematch(t) and not master.rematch(t + 5.0)  # it matches: nothing to do
    master._pubs[M2S_FRAME].undeclare()
    master._pubs[M2S_FRAME] = master.z.declare_publisher("telehaptic/elsewhere/m2s/frame")
    assert not _frames_reach(slave, master, tries=20)
    assert not master.rematch(t + 10.0)  # unmatched from now on
    assert not master.rematch(t + 10.9)  # for less than rematch_after_s: not yet
    assert master.rematch(t + 11.5) and master.redeclared == 1
    assert _frames_reach(slave, master)
    assert not master.rematch(t + 20.0) and master.redeclared == 1  # matched again
    # a second loss, with a shorter wait (the roles': a round trip and 1 s)
    master.rematch_after_s = 0.6
    master._pubs[M2S_FRAME].undeclare()
    master._pubs[M2S_FRAME] = master.z.declare_publisher("telehaptic/elsewhere/m2s/frame")
    assert not master.rematch(t + 30.0)  # unmatched from now on
    assert master.rematch(t + 30.7) and master.redeclared == 2  # 0.7 s: past the 0.6 s
    assert _frames_reach(slave, master)


@pytest.mark.parametrize("dialler", ["tcp"], indirect=True)
def test_over_tcp_a_publisher_is_never_declared_again(dialler):
    """TCP loses no declaration: an unmatched publisher there is a peer not yet here."""
    dialler.peer_alive.set()
    assert not dialler.rematch(100.0) and not dialler.rematch(200.0) and dialler.redeclared == 0


def test_a_new_session_at_the_start_gets_its_timeout_from_when_it_connects():
    """The start's new session is a new dial: cut again before it has a transport, it would
    never get one (its clock starts when Zenoh connects, as the first session's did)."""
    with _answered("tcp") as (link, listener):
        link.unstick(200.0, False)  # connected: the clock runs
        listener.close()  # from now on nothing answers
        assert link.unstick(201.5, False) == "start" and link.reopened == 1
        for now_s in (203.0, 205.0, 230.0):
            assert link.unstick(now_s, False) is None
        assert link.reopened == 1  # the new dial is not cut: nothing has answered it
