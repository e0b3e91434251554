"""Zenoh sessions and streams of the two roles (docs/contract.md key expressions): the
key of each stream, and `Link`, one role's side of the link (a common.ports.Link) with its
liveliness, announcement, end message and the ways a stuck start or direction is opened
again. How the session is configured, and why: telehaptic.link.zenoh_config."""

from __future__ import annotations

import threading
import time
from dataclasses import dataclass, field

import zenoh

from telehaptic.common.config import SecurityConfig, TransportConfig
from telehaptic.common.errors import ConfigError
from telehaptic.common.outcome import END_REASONS, QUIT_REASONS
from telehaptic.common.ports import FRAMES, SENDS
from telehaptic.common.roles import PEER_OF
from telehaptic.common.wire import MAX_MESSAGE_BYTES
from telehaptic.link.endpoints import bare_endpoint, spoken_protocol
from telehaptic.link.security import LinkSecurity, apply_security
from telehaptic.link.start import OPEN_TIMEOUT_MS
from telehaptic.link.zenoh_config import zenoh_config, zenoh_reason


def key(session: str, stream: str) -> str:
    """The key expression of a link key (`m2s_frame` -> telehaptic/<session>/m2s/frame) or of
    a liveliness token (`alive/master`)."""
    return f"telehaptic/{session}/{stream.replace('_', '/', 1)}"


# The peer's frames wait in a Zenoh ring of this many (the newest kept), drained whole each
# tick: no Python call on Zenoh's threads per message (~265 k garbage messages a second
# through a Python callback each stretched the slave's loop to 1 s), and
# room for a tick of a stranger's flood (~90 k a second arrive from one Python flooder here)
# so that the peer's own frame is seldom pushed out. Waiting: at most 4 096 of Zenoh's
# largest message (64 kB), 256 MB; a message longer than a frame is counted, not copied.
INBOX_FRAMES = 4096


@dataclass
class Link:
    """One role's side (a common.ports.Link): publishers for its streams, inboxes for
    the peer's, liveliness. Not `exact`: a real link may lose, delay unevenly or bunch."""

    session_id: str
    role: str
    listen: list[str]
    connect: list[str]
    transport: TransportConfig  # mode, lease, keep-alive
    security: SecurityConfig | None = None  # the [security] section (None: none)
    guard: LinkSecurity | None = None  # how the session is secured (None: by `security` alone)
    full_drains: int = 0  # drains that found the ring full (a flood, or a loop that stalled)
    oversized: int = 0  # messages on a frame key longer than any frame: dropped at the drain
    reopened: int = 0  # times the Zenoh session was opened again (unstick)
    resubscribed: int = 0  # times the peer's frames were subscribed to again (resubscribe)
    redeclared: int = 0  # times a publisher of ours was declared again (rematch)
    start_timeout_s: float = 4.0  # unstick: connected this long without a peer's frame
    rematch_after_s: float = 2.0  # rematch: unmatched this long (the roles: a round trip and 1 s)
    open_timeout_ms: int = OPEN_TIMEOUT_MS  # a handshake given up after this (open_timeout_for)
    peer_alive: threading.Event = field(default_factory=threading.Event)
    peer_seen: threading.Event = field(default_factory=threading.Event)
    end_reason: str | None = None  # what the slave said when its session ended
    hello: bytes = b""  # this role's announcement (telehaptic.link.agreement)
    exact: bool = False
    _stuck_since: float | None = None
    _opened_at: float = 0.0  # time.monotonic() when the Zenoh session was opened
    _resubscribed_at: float | None = None
    _unmatched_since: float | None = None  # rematch: since when a publisher of ours matches nothing
    _rematch_checked_at: float | None = None
    _peer_put_at: float | None = None  # time.monotonic() of the peer's newest liveliness PUT

    def __post_init__(self) -> None:
        if self.role not in SENDS:
            raise ValueError(f"role must be master or slave, not {self.role!r}")
        self._open()

    @property
    def protocol(self) -> str:
        """The protocol the link speaks (tls, quic, tcp, udp): its first endpoint's."""
        return spoken_protocol(self.listen + self.connect)

    @property
    def security_kind(self) -> str:
        """How it is secured: paired, certs (the [security] section's files) or insecure."""
        if self.guard is not None:
            return self.guard.kind
        return "certs" if self.security is not None and self.security.tls else "insecure"

    @property
    def reorders(self) -> bool:
        """Datagrams may be reordered on the way (UDP): Zenoh may then lose a reliable message."""
        return self.protocol == "udp"

    def _open(self) -> None:
        """The Zenoh session and everything declared on it."""
        cfg = zenoh_config(self.listen, self.connect, self.transport, self.open_timeout_ms)
        apply_security(cfg, self.security, self.role, self.guard)
        try:
            self.z = zenoh.open(cfg)
        except zenoh.ZError as exc:
            listen, connect = ([bare_endpoint(ep) for ep in eps] for eps in (self.listen, self.connect))
            raise ConfigError(
                f"cannot open the Zenoh session ({self.transport.mode}, listen {listen}, "
                f"connect {connect}): {zenoh_reason(exc)}"
            ) from None
        self._opened_at = time.monotonic()
        self._unmatched_since = None
        # one frame per tick: the direction's streams together
        self._pubs = {stream: self._publish(stream) for stream in SENDS[self.role]}
        self._rings: dict[str, zenoh.Subscriber] = {}
        for stream in FRAMES:
            if stream not in SENDS[self.role]:
                self._rings[stream] = self._subscribe(stream)
        # The announcement is answerable before the liveliness token says we are here.
        own_dir = "m2s" if self.role == "master" else "s2m"
        self._hello_q = self.z.declare_queryable(key(self.session_id, f"{own_dir}/hello"), self._answer_hello)
        self._subs = []
        # the slave says when (and how) the session ended; the master, that a person quit
        peer_dir = "s2m" if self.role == "master" else "m2s"
        self._subs.append(self.z.declare_subscriber(key(self.session_id, f"{peer_dir}/end"), self._on_end))
        self._token = self.z.liveliness().declare_token(key(self.session_id, f"alive/{self.role}"))
        self._live_sub = self.z.liveliness().declare_subscriber(
            key(self.session_id, f"alive/{PEER_OF[self.role]}"), self._on_liveliness, history=True
        )

    def connected(self) -> bool:
        """Whether Zenoh has a transport to any peer (this session's or anyone's)."""
        return any(True for _ in self.z.info.peers_zid())

    def unstick(
        self, now_s: float, started: bool, quiet_s: float | None = None, unheard_s: float | None = None
    ) -> str | None:
        """Open the Zenoh session again when this side dials (`connect`) and has not
        `started` (no frame of the peer accepted) for start_timeout_s.
        Over UDP with jitter the relay reorders datagrams, and Zenoh drops a reliable message
        that arrives after a later one; a declaration or interest lost at the start is never
        sent again, so a session sat with a direction, the liveliness or the announcement
        dead for good (at 200 ms and 30 ms of jitter 2 of 8 runs; one at 300 ms heard 1 667
        master frames at the slave and none at the master). A new session is a new
        transport, on which both ends declare everything anew, so only the dialling side
        does it (a listener that did too would tear down the other's fresh attempt).

        `quiet_s`: how long ago the peer's newest frame was accepted. Over UDP the same loss
        can strike a transport after the start: a session at 1 s, 30 ms of jitter and 1 % loss
        accepted one slave frame, then none for 60 s while the slave sent 1 800 (1 run in 6).
        So over UDP a started session quiet for start_timeout_s is stuck too; over TCP
        (nothing is lost so) it is an outage, the watchdogs', and the transport is kept.

        `unheard_s`: how long the peer has heard nothing of ours beyond the round trip (its
        echoes' newest stamp of ours, common/inbox.py). The other direction can die so too:
        at 1 s, 30 ms of jitter and 1 % loss, three sessions at once, 2 of 12 ended with the
        master's frames reaching the slave once and then never while the slave's reached the
        master ("cannot start ... ours do not reach it", "master lost"). The echoes ride on a
        frame once a second at most, so twice start_timeout_s is asked of them.

        Never over QUIC: it delivers the declarations, and its dials are slow (6-8 s at 1 s
        one way), so a new session only cut the dial under way (closing a session waits for
        its dial to end): at 1 s one way, 30 ms of jitter and 1 % loss, Zenoh's log showed the
        transport opened and closed within 2 ms, again and again, until the start wait ran
        out ("no slave appeared within 64.32 s", 6 of 48 sessions). Over TCP and TLS the
        start's reopen stays, its clock running from when Zenoh has a transport: a dial under
        way is Zenoh's to finish, and cut it would only start again (a TLS handshake through
        a relay at 200 ms takes its round trips, longer on a loaded machine).

        Returns why it opened a new session ("start", "quiet" or "unheard"), else None."""
        unheard = unheard_s is not None and unheard_s >= 2.0 * self.start_timeout_s
        quiet = quiet_s is not None and quiet_s >= self.start_timeout_s
        lost = started and (quiet or unheard) and self.reorders
        if (started and not lost) or not self.connect or self.protocol == "quic":
            self._stuck_since = None
            return None
        if self._stuck_since is None:
            if not lost and not self.connected():
                return None  # still dialling
            self._stuck_since = now_s - (self.start_timeout_s if lost else 0.0)
        appeared = self._peer_put_at
        if appeared is not None and appeared > self._stuck_since:
            # the peer (re)appeared on a transport: give that one its own start_timeout_s
            # (at 1 s one way a reopen timed from the start cut a transport 2 s after Zenoh
            # had opened it, after a first handshake lost to reordering)
            self._stuck_since = appeared
        if now_s - self._stuck_since >= self.start_timeout_s:
            # the new transport gets start_timeout_s of its own: at the start, from when it connects
            self._stuck_since = now_s if started else None
            self.reopened += 1
            self.close()
            self._open()
            return "start" if not started else "quiet" if quiet else "unheard"
        return None

    def _publish(self, stream: str) -> zenoh.Publisher:
        # best effort over QUIC: the frames as datagrams, never held for a retransmission
        # (QUIC_MIXED); on the other links it changes nothing
        return self.z.declare_publisher(
            key(self.session_id, stream),
            congestion_control=zenoh.CongestionControl.DROP,
            priority=zenoh.Priority.REAL_TIME,
            express=True,
            reliability=zenoh.Reliability.BEST_EFFORT if self.protocol == "quic" else zenoh.Reliability.RELIABLE,
        )

    def _subscribe(self, stream: str) -> zenoh.Subscriber:
        return self.z.declare_subscriber(key(self.session_id, stream), zenoh.handlers.RingChannel(INBOX_FRAMES))

    def resubscribe(self, now_s: float, quiet_s: float | None) -> bool:
        """Over UDP, declare the subscription to the peer's frames again when none has been
        accepted for start_timeout_s (`quiet_s`; None: none yet, timed from the session's
        opening), at most once per start_timeout_s, on either side.

        Zenoh sends a declaration once, and over UDP nothing is sent again: a subscription
        lost to loss or reordering leaves the peer's publisher routing nothing to us, on a
        transport that is otherwise fine (under load at 1 s, 30 ms of jitter and 1 % loss,
        2 of 12 runs had one direction dead after the start; the dialler's reopen makes
        a new transport, which may lose a declaration in the same way). A subscription
        declared again on the same transport goes after everything already sent on it.
        Over TCP nothing is lost so: a quiet peer is an outage (the watchdogs')."""
        if not self.reorders:
            return False
        quiet = now_s - self._opened_at if quiet_s is None else quiet_s
        last = self._resubscribed_at
        if quiet < self.start_timeout_s or (last is not None and now_s - last < self.start_timeout_s):
            return False
        for stream, ring in list(self._rings.items()):
            ring.undeclare()
            self._rings[stream] = self._subscribe(stream)
        self._resubscribed_at = now_s
        self.resubscribed += 1
        return True

    def rematch(self, now_s: float) -> bool:
        """Over UDP, declare our frame publisher again when, with the peer alive, it has
        matched no subscriber for rematch_after_s (the roles: a round trip and 1 s); at most
        that often, on either side.

        A publisher learns the peer's subscribers by an interest it sends when declared, which
        the peer answers with its subscriptions: both are sent once, at the transport's opening
        in a burst with everything else, and over UDP a reordered one is dropped (Zenoh drops a
        reliable message that arrives after a later one). Zenoh's log of a run at 1 s, 30 ms of
        jitter and 1 % loss (three at once) that never moved: the hello answered, then the
        master's frames routed to nobody ("compute_data_route ... return=[]") for 9 s until
        the reopen, whose handshakes failed on the same reordering. The peer's own subscription
        declared again (resubscribe) cannot help then: it goes only where an interest is known.
        A publisher declared again sends a new interest, alone, after everything before it.
        Its answer is a burst again (the subscriptions, then the end of the answer), which the
        same reordering can cut, so asking again as soon as an answer could have come helps:
        at 1 s, 30 ms of jitter and 1 % loss, three at once, seeds 61-72 had their first
        command within 1.3 s of the slave's start in 10 of 12 runs against 5 of 12 at half
        the start timeout (BENCHMARKS.md)."""
        if not self.reorders or not self.peer_alive.is_set():
            self._unmatched_since = None
            return False
        if self._rematch_checked_at is not None and now_s - self._rematch_checked_at < 0.5:
            return False  # a look twice a second: matching_status asks Zenoh's router
        self._rematch_checked_at = now_s
        # zenoh's stub says bool; it returns a MatchingStatus (api-crib: `.matching`)
        unmatched = [s for s, pub in self._pubs.items() if not pub.matching_status.matching]  # type: ignore[attr-defined]
        if not unmatched:
            self._unmatched_since = None
            return False
        if self._unmatched_since is None:
            self._unmatched_since = now_s
        if now_s - self._unmatched_since < self.rematch_after_s:
            return False
        for stream in unmatched:
            self._pubs[stream].undeclare()
            self._pubs[stream] = self._publish(stream)
        self._unmatched_since = now_s  # the new interest's answer takes a round trip
        self.redeclared += 1
        return True

    def _answer_hello(self, query: zenoh.Query) -> None:
        query.reply(query.key_expr, self.hello)

    def _on_liveliness(self, sample: zenoh.Sample) -> None:
        if sample.kind == zenoh.SampleKind.PUT:
            self._peer_put_at = time.monotonic()
            self.peer_seen.set()
            self.peer_alive.set()
        else:
            self.peer_alive.clear()

    def _on_end(self, sample: zenoh.Sample) -> None:
        text = sample.payload.to_bytes()[:64].decode("utf-8", "replace")
        if text in (END_REASONS if self.role == "master" else QUIT_REASONS):  # anything else is ignored
            self.end_reason = text

    def peer_present(self) -> bool:
        return self.peer_alive.is_set()

    def peer_ended(self) -> str | None:
        """On the master, the slave's end of session (goal, collision, time limit, quit), once
        it said so; on the slave, "quit" once the master's person quit."""
        return self.end_reason

    def ask_peer_hello(self, timeout_s: float) -> bytes | None:
        """The peer's announcement, or None when it did not answer within timeout_s."""
        peer_dir = "s2m" if self.role == "master" else "m2s"
        for reply in self.z.get(key(self.session_id, f"{peer_dir}/hello"), timeout=timeout_s):
            if reply.ok is not None:
                return reply.ok.payload.to_bytes()
        return None

    def announce_end(self, reason: str) -> None:
        """The slave's session is over (goal, collision, time limit, quit): tell the master;
        the master's person quit: tell the slave."""
        own_dir = "m2s" if self.role == "master" else "s2m"
        self.z.put(
            key(self.session_id, f"{own_dir}/end"), reason.encode(), congestion_control=zenoh.CongestionControl.BLOCK
        )

    def send(self, stream: str, data: bytes) -> None:
        self._pubs[stream].put(data)

    def drain(self, stream: str) -> list[bytes]:
        """The frames waiting, oldest first. A full ring (INBOX_FRAMES drained at once) has
        dropped some, how many Zenoh does not say: counted in `full_drains`."""
        ring = self._rings[stream]
        out: list[bytes] = []
        for _ in range(INBOX_FRAMES):
            sample = ring.try_recv()
            if sample is None:
                break
            if len(sample.payload) > MAX_MESSAGE_BYTES:
                self.oversized += 1
                continue
            out.append(sample.payload.to_bytes())
        else:
            self.full_drains += 1
        return out

    def close(self) -> None:
        try:
            self.z.close()
        except Exception:  # noqa: BLE001 - closing twice or after a peer crash is fine
            pass
