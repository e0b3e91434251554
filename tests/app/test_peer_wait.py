"""A role waits, safe, for its peer: PeerWait expires only after the peer has been
gone longer than the timeout without a break; Presence says whether it is there."""

from telehaptic.roles import PeerWait, Presence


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
