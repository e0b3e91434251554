"""How long a distributed session's start may take on its link, and how long its peer may
be silent: Zenoh's handshake timeout and lease (telehaptic.link.transport's config) and the
roles' wait for their peer. No Zenoh here: the supervisor of `run` needs the wait too."""

from __future__ import annotations

from telehaptic.common.config import Config

OPEN_TIMEOUT_MS = 2500


# The round trips a link's own handshake takes before Zenoh's: TCP's and TLS 1.3's for TLS;
# for QUIC one, and one more that a third of the dials logged at 1 s one way took (the
# listener's transport opened 2 s after it accepted the QUIC connection in 43 of 62, 4 s in
# 19); none counted for plain TCP and UDP
LINK_ROUND_TRIPS = {"tls": 2, "quic": 2}

# Links that send a lost packet again, one retransmission timeout later: early in a
# connection that is srtt + 4·rttvar with rttvar = rtt/2 after the first sample (RFC 9002
# §6.2.1 for QUIC's PTO, RFC 6298 §2 for TCP's RTO), three round trips
RETRANSMITTING = ("tcp", "tls", "quic")
RETRANSMISSION_ROUND_TRIPS = 3


def _round_trip_s(delay_s: float, jitter_s: float) -> float:
    """A round trip of the link with its jitter's tail (three standard deviations each way)."""
    return 2.0 * (delay_s + 3.0 * jitter_s)


def open_timeout_for(delay_s: float, jitter_s: float, protocol: str = "tcp") -> int:
    """Zenoh's handshake timeout (ms) for a link of this one-way delay: the handshake's two
    round trips (InitSyn/Ack, OpenSyn/Ack), and the link's own (LINK_ROUND_TRIPS), with 1 s of
    room, and never below OPEN_TIMEOUT_MS. At 1 s one way 2.5 s gave up every handshake ("no
    slave appeared within 30 s"). Over QUIC one lost packet of the handshake waits a
    retransmission timeout too (RETRANSMISSION_ROUND_TRIPS). At 1 s one way, 30 ms of jitter
    and 1 % loss a QUIC dial took 6 s or 8 s without a loss, and 7.5 s gave up the 8 s ones.
    The cost: a QUIC dial made during an outage keeps the link down for up to this long
    after it (5.1 s at 200 ms and 30 ms of jitter, 16.3 s at 1 s), where a dial's loss on
    TCP is the kernel's to send again and its timeout stays as it was."""
    round_trips = 2 + LINK_ROUND_TRIPS.get(protocol, 0)
    if protocol == "quic":
        round_trips += RETRANSMISSION_ROUND_TRIPS
    return max(OPEN_TIMEOUT_MS, int(1000 * (round_trips * _round_trip_s(delay_s, jitter_s) + 1.0)))


def lease_for(delay_s: float, jitter_s: float, lease_ms: int, protocol: str) -> int:
    """Zenoh's lease (ms) on a link of this one-way delay: the configured `lease_ms`, or on a
    link that retransmits (RETRANSMITTING) long enough to outlast one retransmission with
    1 s of room, whichever is longer. Until a lost packet comes again what follows it waits
    (a stream), and QUIC's congestion control holds its datagrams back: at 1 s one way,
    30 ms of jitter and 1 % loss over QUIC a 3 s lease expired mid-session ("expired after
    3000 milliseconds" in Zenoh's log; 3 of 48 sessions lost so). At 200 ms and 30 ms of
    jitter it changes nothing (2.7 s against the configured 3 s); at 1 s and 30 ms it is
    7.5 s. Only Zenoh's: the peer's presence (a peer unheard for transport.lease_ms is
    absent, and the robot waits) and the session's record keep the configured lease."""
    if protocol not in RETRANSMITTING:
        return lease_ms
    outlast_s = RETRANSMISSION_ROUND_TRIPS * _round_trip_s(delay_s, jitter_s) + 1.0
    return max(lease_ms, int(1000 * outlast_s))


def start_wait_s(cfg: Config) -> float:
    """How long a role waits at the start for its peer to appear, agree and have a frame
    accepted: transport.peer_timeout_s, stretched as much as TCP's handshake timeout is
    (open_timeout_for), so that a slow link gets as many of Zenoh's handshakes as a 200 ms
    one (30 s there; 64 s at 1 s one way and 30 ms of jitter; over QUIC, whose dials are
    given longer, about four at 1 s). Over UDP with jitter a handshake fails
    when the listener's first frame overtakes its OpenAck (Zenoh: "Received an invalid
    message in response to an OpenSyn"), and each takes about the open timeout: at 1 s,
    30 ms of jitter and 1 % loss, seed 40 failed on each of the six 30 s allowed and
    started on its fifth transport given 90 s."""
    stretch = open_timeout_for(cfg.link.delay_s, cfg.link.jitter_ms / 1000.0) / OPEN_TIMEOUT_MS
    return cfg.transport.peer_timeout_s * max(1.0, stretch)
