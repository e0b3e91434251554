"""How long a distributed session's start may take on its link: Zenoh's handshake timeout
(telehaptic.link.transport's config) and the roles' wait for their peer. No Zenoh here: the
supervisor of `run` needs the second too."""

from __future__ import annotations

from telehaptic.common.config import Config

OPEN_TIMEOUT_MS = 2500


# The round trips a link's own handshake takes before Zenoh's: TCP's and TLS 1.3's for TLS,
# QUIC's one (its TLS is inside it); none counted for plain TCP and UDP, as before
LINK_ROUND_TRIPS = {"tls": 2, "quic": 1}


def open_timeout_for(delay_s: float, jitter_s: float, protocol: str = "tcp") -> int:
    """Zenoh's handshake timeout (ms) for a link of this one-way delay: the handshake's two
    round trips (InitSyn/Ack, OpenSyn/Ack), and the link's own (LINK_ROUND_TRIPS), with the
    jitter's tail and 1 s of room, and never below OPEN_TIMEOUT_MS. At 1 s one way 2.5 s
    gave up every handshake ("no slave appeared within 30 s")."""
    round_trips = 2 + LINK_ROUND_TRIPS.get(protocol, 0)
    return max(OPEN_TIMEOUT_MS, int(1000 * (2 * round_trips * (delay_s + 3 * jitter_s) + 1.0)))


def start_wait_s(cfg: Config) -> float:
    """How long a role waits at the start for its peer to appear, agree and have a frame
    accepted: transport.peer_timeout_s, stretched as much as the handshake's timeout is
    (open_timeout_for), so that a slow link gets as many handshakes as a 200 ms one (30 s
    there; 64 s at 1 s one way and 30 ms of jitter). Over UDP with jitter a handshake fails
    when the listener's first frame overtakes its OpenAck (Zenoh: "Received an invalid
    message in response to an OpenSyn"), and each takes about the open timeout: at 1 s,
    30 ms of jitter and 1 % loss, seed 40 failed on each of the six 30 s allowed and
    started on its fifth transport given 90 s."""
    stretch = open_timeout_for(cfg.link.delay_s, cfg.link.jitter_ms / 1000.0) / OPEN_TIMEOUT_MS
    return cfg.transport.peer_timeout_s * max(1.0, stretch)
