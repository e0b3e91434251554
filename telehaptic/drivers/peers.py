"""What both distributed roles share about their peer and their process: SIGTERM/SIGINT as
a stop, waiting for the peer, whether it is present (liveliness and frames together), how
long it has been gone, a stuck start or direction opened again, a start that cannot happen,
and the report written at the end."""

from __future__ import annotations

import json
import signal
import threading
import time
from typing import TYPE_CHECKING, Any, Protocol, cast

from telehaptic.chatter import LOG
from telehaptic.common.echoes import unheard_s
from telehaptic.common.inbox import FrameInbox
from telehaptic.common.ports import Link
from telehaptic.common.roles import PEER_OF
from telehaptic.drivers.loop import FixedRateLoop
from telehaptic.files import write_atomically
from telehaptic.link.endpoints import bare_endpoint

if TYPE_CHECKING:
    from telehaptic.link.transport import Link as TransportLink


class RoleLink(Link, Protocol):
    """A role's side of the link as the roles' loops use it: a common.ports.Link that also says
    whether the peer is there and how it ended the session (telehaptic.link.transport.Link over
    Zenoh; the parity test's in-process link)."""

    def peer_present(self) -> bool: ...

    def peer_ended(self) -> str | None: ...

    def announce_end(self, reason: str) -> None: ...


class Stop:
    """Set by SIGTERM/SIGINT: the loop ends at the next tick and the report is written."""

    def __init__(self) -> None:
        self.event = threading.Event()
        for sig in (signal.SIGTERM, signal.SIGINT):
            signal.signal(sig, lambda *_: self.event.set())


# The slave says how the session ended until the master has gone (its liveliness token
# withdrawn), again every END_REPEAT_S, for at most END_HEARD_S: the round trip of a 1 s
# one-way link with room. A put is queued, not sent, when it returns: a slave that stalled
# right after it (a loaded machine) left the master waiting out its peer timeout, and one
# end lost on UDP would do the same.
END_REPEAT_S = 0.5
END_HEARD_S = 3.0


def tell_the_end(link: RoleLink, reason: str) -> bool:
    """Announce `reason` until the peer has left; False when it was still there at the bound."""
    deadline = time.monotonic() + END_HEARD_S
    while True:
        link.announce_end(reason)
        repeat_at = min(deadline, time.monotonic() + END_REPEAT_S)
        while time.monotonic() < repeat_at:
            if not link.peer_present():
                return True
            time.sleep(0.01)
        if time.monotonic() >= deadline:
            return False


def write_report(path: str | None, report: dict[str, Any]) -> None:
    if path:
        write_atomically(path, json.dumps(report) + "\n")


# A start that has not happened says why by then, even on a slow link whose start waits
# longer for its handshakes (telehaptic.link.start.start_wait_s: 64 s at 1 s one way)
SAY_WHY_AFTER_S = 30.0


def wait_for_peer(link: TransportLink, stop: Stop, role: str, timeout_s: float) -> bool:
    """Wait for the peer's liveliness; after SAY_WHY_AFTER_S, and at the end, one line why not."""
    peer = PEER_OF[role]
    started = time.monotonic()
    deadline, said = started + timeout_s, False
    while not link.peer_seen.wait(0.1):
        unstick(link)
        now, session = time.monotonic(), f"session '{link.session_id}'"
        if stop.event.is_set() or now > deadline:
            LOG.warning(f"no {peer} appeared within {timeout_s:g} s on {session}: {why_no_peer(link)}")
            return False
        if not said and now - started >= SAY_WHY_AFTER_S:
            said = True
            LOG.warning(
                f"no {peer} yet after {SAY_WHY_AFTER_S:g} s on {session}: {why_no_peer(link)}; "
                f"waiting up to {timeout_s:g} s (a slow link's handshakes)"
            )
    return True


def why_no_peer(link: TransportLink) -> str:
    """Why no peer is there, as far as this side can tell: Zenoh has no transport to anyone
    (nothing answers, or only what is not of this pairing), or it has one, to a session
    without this session's peer in it."""
    role = link.role
    if link.connected():
        return f"Zenoh is connected, but no {PEER_OF[role]} of this session is there (the same --session on both?)"
    pairing = " of this pairing" if link.security_kind == "paired" else ""
    where = ", ".join(bare_endpoint(ep) for ep in link.connect or link.listen)
    if link.connect:
        return f"nothing{pairing} answers at {where} (is the {PEER_OF[role]} running and listening there?)"
    return f"no one{pairing} has connected to {where}"


class Presence:
    """Whether the peer is there: its liveliness token and its own frames together (a
    stranger holding `alive/master` would hide a killed master, and the slave run to its time
    limit). Once a frame has been accepted, a peer unheard for `silence_s` (the
    Zenoh lease: its frames come every heartbeat, or wave refresh, when it is alive) is
    gone, whatever the liveliness says. A peer whose token went is gone at once (a killed
    process; what the link still held for it arrives within `grace_s`), and back once its
    frames have gone on for longer than that: a Zenoh session opened again
    (telehaptic.link.transport.Link.unstick) whose new token's declaration was lost on a
    reordering link (two of ten UDP sessions ended "slave gone" without it)."""

    def __init__(self, silence_s: float, grace_s: float = 1.0) -> None:
        self.silence_s, self.grace_s = silence_s, grace_s
        self.accepted = 0
        self.heard_at: float | None = None
        self.alive = False
        self.gone_at: float | None = None  # when the token last went

    def present(self, alive: bool, accepted: int, now: float) -> bool:
        if accepted != self.accepted:
            self.accepted, self.heard_at = accepted, now
        if self.alive and not alive:
            self.gone_at = now
        self.alive = alive
        if self.heard_at is None:
            return alive
        back = self.gone_at is not None and self.heard_at - self.gone_at > self.grace_s
        return now - self.heard_at <= self.silence_s and (alive or back)


class PeerWait:
    """How long a role has been without its peer (liveliness); `expired` once that
    exceeds the timeout, so that a role waits, safe, for the peer to come back."""

    def __init__(self, timeout_s: float) -> None:
        self.timeout_s = timeout_s
        self.gone_since: float | None = None

    def expired(self, alive: bool, now: float) -> bool:
        if alive:
            self.gone_since = None
        elif self.gone_since is None:
            self.gone_since = now
        return self.gone_since is not None and now - self.gone_since > self.timeout_s


REOPEN_WHY = {
    "start": "no frame of the {peer} accepted yet",
    "quiet": "no frame of the {peer} accepted for a while",
    "unheard": "the {peer} has not heard this side for a while (its echoes)",
}


def unstick(role_link: RoleLink, inbox: FrameInbox | None = None, now_ns: int = 0) -> None:
    """A new Zenoh session when the start (not over QUIC), or over UDP a direction, is stuck
    (telehaptic.link.transport.Link.unstick); `inbox`: the peer's frames accepted so far.
    Only the dialling side ever opens one; over UDP both subscribe to the peer's frames
    again when they have been quiet (Link.resubscribe), and declare their own again when
    no subscription of the peer matches them (Link.rematch)."""
    unstick = getattr(role_link, "unstick", None)  # an in-process link (tests) has none
    if unstick is None:
        return
    link = cast("TransportLink", role_link)
    if inbox is not None:  # either side, over UDP: a subscription lost (Link.resubscribe)
        quiet_s = None if inbox.last_accepted_ns is None else (now_ns - inbox.last_accepted_ns) / 1e9
        if link.resubscribe(time.monotonic(), quiet_s):
            LOG.info(f"no frame of the {PEER_OF[link.role]} accepted lately: subscribing to its frames again")
    if link.rematch(time.monotonic()):  # either side, over UDP: the peer's subscription unknown
        LOG.info(f"no subscription of the {PEER_OF[link.role]} matches our frames: declaring them again")
    if not link.connect:
        return
    if inbox is None or inbox.last_accepted_ns is None:
        why = unstick(time.monotonic(), False)
    else:
        why = unstick(time.monotonic(), True, (now_ns - inbox.last_accepted_ns) / 1e9, unheard_s(inbox, now_ns))
    if why is not None:
        reason = REOPEN_WHY[why].format(peer=PEER_OF[link.role])
        LOG.info(f"{reason}: opening the Zenoh session again (a new transport)")


def cannot_start(role: str, inbox: FrameInbox, ticks: int, rate_hz: float, timeout_s: float) -> bool:
    """A session that has run `ticks` without accepting one frame of its peer for timeout_s
    cannot start (rather than sit silent to its time limit): one line why."""
    if inbox.accepted or ticks < timeout_s * rate_hz:
        return False
    peer = PEER_OF[role]
    if inbox.heard is None:
        why = f"no frame of the {peer} arrived in {timeout_s:g} s (its liveliness is there)"
    elif inbox.clock() is not None:
        why = f"every frame of the {peer} arrived older than transport.max_age_s ({inbox.old} in {timeout_s:g} s)"
    else:
        why = f"no handshake with the {peer} in {timeout_s:g} s: its frames arrive, ours do not reach it"
    LOG.warning(f"cannot start: {why}")
    return True


def print_notes(role: str, notes: list[str]) -> None:
    """The node's lines (a clock skew, stale frames, a second peer) to this role's log."""
    while notes:
        LOG.warning(notes.pop(0))


def period_ms(loop: FixedRateLoop | None, dt_s: float) -> float:
    s = loop.starts_ns if loop is not None else []
    return (s[-1] - s[-2]) / 1e6 if len(s) > 1 else dt_s * 1e3
