"""The two sides agree or refuse: what each announces when they meet.

Passivity and decoding depend on parameters both sides must share: the wave
impedance b, the rate (every energy is a sum of u^2/2 dt), the deadband
(the receiver's credit for withheld samples is the sender's band), the wave's
dimensions, the protocol version; and they must be in the same session on the
same map. Each side's keep-alive (the longest it goes without a command, or a
guidance, while live) must also stay below the other's watchdog, or the peer
would stop between two of them. Each role answers a query for its announcement
(`telehaptic/<session>/<its direction>/hello`) and asks the other's before its
loop starts; a disagreement ends both with one line and exit status 2.
"""

from __future__ import annotations

import hashlib
import json
import time
from typing import TYPE_CHECKING, Any

from telehaptic.common.config import Config
from telehaptic.common.errors import ConfigError
from telehaptic.common.maps import MapSpec
from telehaptic.common.wire import VERSION
from telehaptic.session import band_of

if TYPE_CHECKING:
    from telehaptic.link.transport import Link

MAX_HELLO_BYTES = 1024
WAVE_DIMENSIONS = 1  # the 1-DoF speed channel; a 2-DoF wave would say 2


def map_digest(spec: MapSpec) -> str:
    """A short digest of the map's geometry, so that two files of one name must match too."""
    text = repr((spec.size_m, spec.start, spec.start_theta_rad, spec.goal, spec.walls, spec.circles))
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def keep_alive_s(cfg: Config, role: str) -> float:
    """The longest this role goes without a command (master) or a guidance (slave) while
    live: the heartbeat when its stream is coded, else the stream's own period."""
    s, d = cfg.session, cfg.deadband
    if role == "master":
        period, coded = s.cmd_divider() / s.rate_hz, d.omega_radps > 0.0
    else:
        period, coded = s.perception_divider / s.rate_hz, d.guide_heading_deg > 0.0
    return max(period, cfg.transport.heartbeat_s) if coded else period


def announcement(cfg: Config, spec: MapSpec, role: str, session: str) -> dict[str, Any]:
    band = band_of(cfg)
    return {
        "keep_alive_s": keep_alive_s(cfg, role),
        "watchdog_s": cfg.transport.watchdog_s,
        "protocol": VERSION,
        "role": role,
        "session": session,
        "map": spec.name,
        "map_digest": map_digest(spec),
        "rate_hz": cfg.session.rate_hz,
        "b": cfg.wave.b,
        "deadband": band.label(),
        "deadband_directions": cfg.deadband.directions,
        "deadband_signal": cfg.deadband.signal,
        "deadband_predict": cfg.deadband.predict,
        "delta_min": band.delta_min,
        "wave_dimensions": WAVE_DIMENSIONS,
        "operator_heading": cfg.operator.heading,
    }


def encode_announcement(hello: dict[str, Any]) -> bytes:
    return json.dumps(hello, sort_keys=True).encode()


def decode_announcement(data: bytes) -> dict[str, Any]:
    """The peer's announcement; ConfigError for anything that is not one."""
    if len(data) > MAX_HELLO_BYTES:
        raise ConfigError(f"the peer's announcement is {len(data)} bytes (at most {MAX_HELLO_BYTES})")
    try:
        hello = json.loads(data)
    except (UnicodeDecodeError, json.JSONDecodeError):
        raise ConfigError("the peer's announcement is not JSON") from None
    if not isinstance(hello, dict) or "protocol" not in hello:
        raise ConfigError("the peer's announcement is not a telehaptic one")
    return hello


def disagreement(ours: dict[str, Any], theirs: dict[str, Any]) -> str | None:
    """The first parameter the two sides differ on, as one line; None when they agree."""
    peer = theirs.get("role", "peer")
    if theirs.get("protocol") != ours["protocol"]:
        return f"protocol version {ours['protocol']} here, {theirs.get('protocol')!r} on the {peer}"
    for name in (
        "session",
        "map",
        "map_digest",
        "rate_hz",
        "b",
        "deadband",
        "deadband_directions",
        "deadband_signal",
        "deadband_predict",
        "delta_min",
        "wave_dimensions",
        "operator_heading",
    ):
        if theirs.get(name) != ours[name]:
            what = {
                "map_digest": "the map's geometry",
                "b": "wave.b",
                "rate_hz": "session.rate_hz",
                "delta_min": "deadband.delta_min",
                "operator_heading": "operator.heading",
                "deadband_predict": "deadband.predict",
            }.get(name, name)
            if name == "map_digest":
                return f"{what} differs between here and the {peer} (the same name, another file?)"
            return f"{what} is {ours[name]!r} here but {theirs.get(name)!r} on the {peer}"
    return _keep_alive_disagreement(ours, theirs, peer)


def _keep_alive_disagreement(ours: dict[str, Any], theirs: dict[str, Any], peer: str) -> str | None:
    stream = {"master": "command", "slave": "guidance"}
    for a, b, who, other in ((theirs, ours, f"the {peer}", "here"), (ours, theirs, "this side", f"on the {peer}")):
        alive, watchdog = a.get("keep_alive_s"), b.get("watchdog_s")
        if not isinstance(alive, (int, float)) or not isinstance(watchdog, (int, float)):
            return f"the {peer}'s announcement has no keep-alive or watchdog"
        if alive >= watchdog:
            return (
                f"{who} sends its {stream.get(a.get('role', ''), 'keep-alive')} at least every {alive:g} s, "
                f"not below transport.watchdog_s = {watchdog:g} s {other} (transport.heartbeat_s)"
            )
    return None


def check_with_peer(link: Link, role: str, timeout_s: float) -> None:
    """Ask the peer's announcement and compare; ConfigError (exit 2) when they differ or
    it does not answer. On a disagreement, stay long enough for the peer's own question
    to be answered, so that both sides say why they end."""

    deadline = time.monotonic() + timeout_s
    data = None
    while data is None and time.monotonic() < deadline:
        data = link.ask_peer_hello(min(2.5, max(0.1, deadline - time.monotonic())))
        if data is None and hasattr(link, "unstick"):  # its queryable's declaration lost?
            link.unstick(time.monotonic(), False)
            time.sleep(0.1)  # a query to no known queryable returns at once
    peer = "slave" if role == "master" else "master"
    if data is None:
        raise ConfigError(
            f"{role}: the {peer} did not announce its session parameters within {timeout_s:g} s "
            f"(a telehaptic from before protocol {VERSION}?)"
        )
    ours = json.loads(link.hello)
    why = disagreement(ours, decode_announcement(data))
    if why is not None:
        time.sleep(1.5)
        raise ConfigError(f"{role}: the {peer} does not agree: {why}; both end")
