"""The Zenoh configuration of a role's session (and of a test's or bench's own).

Settings, and why:
  * mode peer, explicit listen/connect endpoints, multicast scouting off and
    gossip off: a peer that learns the other's locators by gossip would
    connect to it directly and bypass the netem relay (and a bare Config
    listens on every interface and joins multicast).
  * lease 3 s, keep-alive every lease/4 = 0.75 s: keep-alives still arrive
    every 0.75 s over a 1 s one-way link, so it is not declared dead; a
    killed process is seen at once anyway (its socket closes), a frozen one
    after at most the lease. The slave's own command watchdog (0.5 s) is the
    fast safety net. A slow link that retransmits (TCP, TLS, QUIC) gets a lease
    that outlasts a retransmission (telehaptic.link.start.lease_for; the roles
    set it).
  * redial every 0.5-1 s, and give up a handshake after 2.5 s (Zenoh's 10 s
    default kept a UDP link down ~7 s after a 10 s outage had ended: the dial
    made during the outage waited for its lost handshake).
  * one publisher per direction (`m2s/frame`, `s2m/frame`: a tick's wave, cmd
    or guide travel in one frame): priority REAL_TIME, express (no batching:
    small 20 Hz-1 kHz messages would otherwise wait for a batch to fill; a lone
    sparse message is not delayed either way, BENCHMARKS.md) and congestion
    control DROP (a stale haptic sample is worth nothing; the control loop must
    never block on a full queue).
"""

from __future__ import annotations

import json
import re

import zenoh

from telehaptic.common.config import TransportConfig
from telehaptic.configfile import load_config
from telehaptic.link.start import OPEN_TIMEOUT_MS

RETRY = {"period_init_ms": 500, "period_max_ms": 1000, "period_increase_factor": 1.5}
MAX_ZENOH_MESSAGE_BYTES = 64 * 1024


RUST_PLACE = re.compile(r"\s+at /\S+?\.rs:\d+\.?")  # " at /root/.cargo/.../tcp.rs:61." in Zenoh's errors


def zenoh_reason(exc: BaseException) -> str:
    """Zenoh's error in one short line: the innermost reason, without its Rust source places
    ("Address already in use (os error 98)", not three nested messages with file paths)."""
    text = RUST_PLACE.sub("", str(exc))
    inner = text.rsplit("[", 1)[-1].rstrip("]. ")
    return inner.split(": ", 1)[-1] if "os error" in inner else text


def zenoh_config(
    listen: list[str],
    connect: list[str],
    transport: TransportConfig | None = None,
    open_timeout_ms: int = OPEN_TIMEOUT_MS,
) -> zenoh.Config:
    """A Zenoh config for one role (or a test's or bench's own session): the mode, lease and
    keep-alive of `transport` (a TransportConfig; None: the shipped defaults)."""
    if transport is None:
        transport = load_config().transport
    mode, lease_ms, keep_alive = transport.mode, transport.lease_ms, transport.keep_alive
    c = zenoh.Config()
    c.insert_json5("mode", json.dumps(mode))
    c.insert_json5("listen/endpoints", json.dumps(list(listen)))
    c.insert_json5("connect/endpoints", json.dumps(list(connect)))
    c.insert_json5("scouting/multicast/enabled", "false")
    c.insert_json5("scouting/gossip/enabled", "false")
    c.insert_json5("transport/link/tx/lease", json.dumps(lease_ms))
    c.insert_json5("transport/link/tx/keep_alive", json.dumps(keep_alive))
    # Redial a lost peer every 0.5-1 s (Zenoh's default backs off further): after an
    # outage the link should come back as soon as the network does.
    c.insert_json5("connect/retry", json.dumps(RETRY))
    # A dial whose handshake was lost (an outage on UDP: nothing holds the packets)
    # waits this long before the next one; Zenoh's 10 s default kept the link down
    # ~7 s after a 10 s outage had ended. 2.5 s covers the handshake's two round
    # trips over the 200 ms links of the thesis (0.8 s) with room. A link slower than
    # about 600 ms one way needs more (open_timeout_for): its handshakes would time out.
    c.insert_json5("transport/unicast/open_timeout", json.dumps(open_timeout_ms))
    # Nothing in the protocol is bigger than 1 kB (a frame: 256 bytes at most, an
    # announcement 1 kB): Zenoh's 1 GiB default let a 900 MB message take the slave to
    # 2.3 GB. Past this Zenoh drops the message and closes that link.
    c.insert_json5("transport/link/rx/max_message_size", json.dumps(MAX_ZENOH_MESSAGE_BYTES))
    return c
