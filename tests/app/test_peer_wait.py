"""A role waits, safe, for its peer: PeerWait expires only after the peer has been
gone longer than the timeout without a break."""

from telehaptic.roles import PeerWait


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
