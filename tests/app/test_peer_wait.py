"""A role waits, safe, for its peer: PeerWait expires only after the peer has been
gone longer than the timeout without a break; Presence says whether it is there."""

import time

from telehaptic.drivers import peers
from telehaptic.drivers.peers import PeerWait, Presence, tell_the_end


def test_expires_after_the_timeout_and_a_return_resets_it():
    w = PeerWait(2.0)
    assert not w.expired(True, 0.0)
    assert not w.expired(False, 1.0)  # gone since 1.0
    assert not w.expired(False, 2.9)
    assert w.expired(False, 3.1)
    assert not w.expired(True, 3.2)  # back: the wait starts again
    assert not w.expired(False, 4.0)
    assert not w.expired(False, 5.9)
    assert w.expired(False, 6.1)


def test_presence_needs_the_frames_and_the_token_and_takes_a_peer_back_on_its_frames():
    p = Presence(silence_s=3.0, grace_s=1.2)
    assert not p.present(False, 0, 0.0) and p.present(True, 0, 0.1)  # before a frame: the token
    assert p.present(True, 5, 1.0)
    assert not p.present(True, 5, 4.5)  # a token without frames for the lease (finding 7)
    assert p.present(True, 9, 5.0)
    assert not p.present(False, 10, 5.1)  # the token went (a kill): gone at once ...
    assert not p.present(False, 12, 6.0)  # ... frames still in the link within the grace
    assert p.present(False, 15, 6.5)  # frames going on past it: a new session, its token lost
    assert not p.present(False, 15, 9.6)  # and gone again once they stop for the lease


class _Leaving:
    """A link whose peer leaves `after_s` after the first announcement (None: never)."""

    def __init__(self, after_s):
        self.after_s, self.said, self.first = after_s, [], None

    def announce_end(self, reason):
        self.said.append(reason)
        self.first = self.first or time.monotonic()

    def peer_present(self):
        return self.after_s is None or time.monotonic() - self.first < self.after_s


def test_the_end_is_said_again_until_the_peer_has_left(monkeypatch):
    monkeypatch.setattr(peers, "END_REPEAT_S", 0.05)
    monkeypatch.setattr(peers, "END_HEARD_S", 0.4)
    slow = _Leaving(after_s=0.12)
    assert tell_the_end(slow, "goal") and slow.said in (["goal"] * 2, ["goal"] * 3)
    gone = _Leaving(after_s=0.0)
    assert tell_the_end(gone, "goal") and gone.said == ["goal"]
    stays = _Leaving(after_s=None)
    t0 = time.monotonic()
    assert not tell_the_end(stays, "time limit")
    assert 0.4 <= time.monotonic() - t0 < 1.0 and 7 <= len(stays.said) <= 9


def _alone(tmp_path, delay_ms):
    """A slave with no master, peer_timeout_s = 1: its line says how long it waited."""
    import socket
    import subprocess
    import sys

    from telehaptic.link.endpoints import free_port

    cmd = [sys.executable, "-m", "telehaptic", "slave", "--listen", f"udp/127.0.0.1:{free_port(socket.SOCK_DGRAM)}"]
    cmd += ["--delay-ms", str(delay_ms), "--set", "transport.peer_timeout_s=1", "--session", "alone"]
    cmd += ["--report", str(tmp_path / f"{delay_ms}.json")]
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=60)
    assert r.returncode == 1, r.stderr
    return r.stderr


def test_the_start_waits_for_as_many_handshakes_on_a_slow_link(tmp_path):
    """transport.peer_timeout_s at the thesis's 200 ms; at 1 s one way stretched as Zenoh's
    handshake timeout is (telehaptic.link.start.start_wait_s: 5.0 s against 2.5 s), so that a link
    whose handshakes may fail to reordering gets as many of them (issue 16: at 1 s, 30 ms of
    jitter and 1 % loss one session in eight had not started in 30 s)."""
    assert "no master appeared within 1 s" in _alone(tmp_path, 200)
    assert "no master appeared within 2 s" in _alone(tmp_path, 1000)


def test_a_link_that_retransmits_gets_a_lease_that_outlasts_a_retransmission():
    """At 1 s one way over QUIC a 3 s lease expired mid-session after a loss (Zenoh's log:
    "expired after 3000 milliseconds"): the lease there outlasts a retransmission timeout
    (three round trips) and a second; plain UDP sends nothing again, and at the thesis's
    200 ms the configured lease stands."""
    from telehaptic.link.start import lease_for, open_timeout_for

    for protocol in ("tcp", "tls", "quic", "udp"):
        assert lease_for(0.2, 0.0, 3000, protocol) == 3000
    for protocol in ("tcp", "tls", "quic"):
        assert lease_for(1.0, 0.03, 3000, protocol) == 3 * 2180 + 1000
    assert lease_for(1.0, 0.03, 3000, "udp") == 3000
    assert lease_for(1.0, 0.0, 20_000, "quic") == 20_000  # a longer configured lease stands
    # a QUIC dial at 1 s took 6 s or 8 s without a loss: its timeout allows 8 s and a
    # retransmission, where 7.5 s gave up the slower third
    assert open_timeout_for(1.0, 0.03, "quic") == int(1000 * (7 * 2.18 + 1.0))
    assert open_timeout_for(1.0, 0.03, "tls") == int(1000 * (4 * 2.18 + 1.0))  # unchanged


def test_the_start_says_why_no_peer_came_at_the_end_and_after_30_s(monkeypatch, caplog):
    """A slow link's start waits longer than 30 s (64 s at 1 s one way); by 30 s it says
    why, as its last line does: what this side can tell of the peer's absence."""
    import logging
    import threading

    from telehaptic.chatter import LOG
    from telehaptic.drivers.peers import Stop, wait_for_peer

    class _Waiting:
        session_id, role, security_kind = "s1", "master", "paired"
        connect, listen = ["quic/127.0.0.1:7447?mixed_rel=1"], []

        def __init__(self, connected):
            self.peer_seen, self._connected = threading.Event(), connected

        def connected(self):
            return self._connected

    monkeypatch.setattr(peers, "SAY_WHY_AFTER_S", 0.2)
    monkeypatch.setattr(LOG, "propagate", True)  # caplog hears it whatever chatter.setup set
    with caplog.at_level(logging.WARNING, logger=LOG.name):
        assert not wait_for_peer(_Waiting(False), Stop(), "master", 0.5)
        assert not wait_for_peer(_Waiting(True), Stop(), "master", 0.1)
    lines = [r.getMessage() for r in caplog.records]
    assert lines[0].startswith("no slave yet after 0.2 s on session 's1': nothing of this pairing answers at ")
    assert "quic/127.0.0.1:7447 (is the slave running" in lines[0] and "waiting up to 0.5 s" in lines[0]
    assert lines[1].startswith("no slave appeared within 0.5 s on session 's1': nothing of this pairing")
    assert lines[2].endswith("Zenoh is connected, but no slave of this session is there (the same --session on both?)")
    assert len(lines) == 3  # the second never reached 0.2 s: only its last line


def test_a_role_alone_says_nothing_answers_or_no_one_connected(tmp_path):
    import socket
    import subprocess
    import sys

    from telehaptic.link.endpoints import free_port

    said = _alone(tmp_path, 200)
    assert "no master appeared within 1 s on session 'alone': no one of this pairing has connected to quic/" in said
    port = free_port(socket.SOCK_STREAM)
    cmd = [sys.executable, "-m", "telehaptic", "master", "--connect", f"tcp/127.0.0.1:{port}", "--session", "alone"]
    cmd += ["--set", "transport.peer_timeout_s=1", "--report", str(tmp_path / "m.json")]
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=60)
    assert r.returncode == 1
    assert f"nothing of this pairing answers at tls/127.0.0.1:{port} (is the slave running and listening" in r.stderr
