"""The distributed drivers' entry point (`telehaptic slave|master`): the role's endpoints,
session name, recording and Zenoh session set up from its options, then the role's loop
(telehaptic.drivers.slave_role, telehaptic.drivers.master_role). Each role writes a report
(JSON) that `telehaptic run` merges into the run summary."""

from __future__ import annotations

import dataclasses
import os
import signal
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

from telehaptic import chatter
from telehaptic.chatter import LOG
from telehaptic.common.config import Config, check_session_name
from telehaptic.common.errors import ConfigError
from telehaptic.common.maps import MapSpec
from telehaptic.common.roles import PEER_OF
from telehaptic.drivers.master_role import run_master
from telehaptic.drivers.slave_role import run_slave
from telehaptic.link.agreement import announcement, encode_announcement
from telehaptic.link.endpoints import bare_endpoint, parse_endpoint, spoken_protocol
from telehaptic.link.security import INSECURE, LinkSecurity, link_security, secured_endpoint
from telehaptic.link.start import LINK_ROUND_TRIPS, lease_for, open_timeout_for
from telehaptic.person.inputs import InputFiles, check_terminal, replay_of
from telehaptic.session import ConfigSources, SessionOptions, load_session
from telehaptic.telemetry.viewer import check_reachable, parse_viewer_address

if TYPE_CHECKING:
    from telehaptic.link.transport import Link
    from telehaptic.telemetry.handoff import Telemetry


@dataclass(frozen=True)
class RoleOptions:
    """One role's process options (docs/contract.md "CLI"): where it listens or dials (empty:
    the config's transport.listen/connect), the session's name (None: transport.session),
    its report, recording and live viewer, how much it says, and for the slave the progress
    file `run` reads, for the master a person's input files; its credentials (docs/security.md)."""

    role: str
    listen: tuple[str, ...] = ()
    connect: tuple[str, ...] = ()
    session: str | None = None
    report: str | None = None
    rrd: str | None = None
    viewer: str | None = None
    recording_id: str | None = None
    verbosity: int = 0
    progress_file: str | None = None
    inputs: InputFiles = field(default_factory=InputFiles)
    pair: str | None = None  # the pairing file (None: the user's own on loopback)
    insecure: bool = False


SWITCH_INTERVAL_S = 0.0002


def run_role(options: RoleOptions, request: SessionOptions, sources: ConfigSources) -> int:
    role = options.role
    chatter.setup(role, options.verbosity)
    if request.loss is not None:  # a role drops nothing: refused, not ignored
        raise ConfigError(f"--loss: a {role} drops nothing; the link does (telehaptic netem --loss P, or the network)")
    if role == "master":
        request = dataclasses.replace(request, operator=options.inputs.operator(request.operator))
    cfg, opts, spec = load_session(request, sources, distributed=True)
    replay = None
    if role == "master":
        check_terminal(cfg.operator.kind)
        replay = replay_of(cfg.operator.kind, options.inputs)
    given = _endpoints(options, cfg)
    listen, connect, transport = given
    security = link_security(role, listen + connect, cfg.security, options.pair, options.insecure)
    if security.pairing is not None:
        listen, connect = [secured_endpoint(ep) for ep in listen], [secured_endpoint(ep) for ep in connect]
    session = options.session if options.session is not None else cfg.transport.session
    check_session_name(session, "--session")
    tel = _role_telemetry(options, cfg, spec, opts.algorithm, session)
    # The loop takes the GIL back within 0.2 ms from any other thread of the role (Zenoh's
    # callbacks): Python's 5 ms default is five ticks at 1 kHz
    sys.setswitchinterval(SWITCH_INTERVAL_S)
    link = _open_link(role, cfg, spec, session, listen, connect, security)
    where = ", ".join([*(f"listening on {ep}" for ep in given[0]), *(f"dialling {ep}" for ep in given[1])])
    LOG.info(f"{where}: session '{session}', {spec.name}, {opts.algorithm}, waiting for the {PEER_OF[role]}")
    _say_security(security, link.protocol)
    try:
        if role == "slave":
            return run_slave(opts, cfg, spec, link, options.report, tel, options.progress_file, transport)
        return run_master(cfg, link, options.report, tel, spec, replay, options.inputs.record)
    finally:
        link.close()
        if tel is not None:
            tel.close()
        # The role's work is done (report written, link and recording closed). A SIGTERM
        # from now on (`run`, or a test, stopping a master that heard the slave's end) asks
        # for what is under way: ignored, it cannot kill the interpreter as it shuts down
        # (Python resets its own handlers to the default then), and the exit status stays 0.
        for sig in (signal.SIGTERM, signal.SIGINT):
            signal.signal(sig, signal.SIG_IGN)


def _say_security(security: LinkSecurity, protocol: str) -> None:
    if security.kind == INSECURE:
        LOG.warning("INSECURE: nothing is encrypted or authenticated; anyone who reaches a port can drive the robot")
    elif security.pairing is not None:
        over = "TLS over TCP" if protocol == "tls" else "QUIC over UDP" if protocol == "quic" else protocol
        LOG.info(f"paired: mutual TLS ({over}) with pairing {security.pairing.fingerprint} ({security.pairing.source})")


def _endpoints(options: RoleOptions, cfg: Config) -> tuple[list[str], list[str], str]:
    """(listen, connect, the protocol the report names): the options', else the config's;
    each endpoint's protocol agrees with the security asked: `tls/` with security.tls, `tcp/`
    or `udp/` when insecure, and when paired those two (spoken as TLS and QUIC) or `tls/` and
    `quic/` themselves."""
    listen = list(options.listen) or list(cfg.transport.listen)
    connect = list(options.connect) or list(cfg.transport.connect)
    if not listen and not connect:
        raise ConfigError(
            f"{options.role}: no endpoint: give --listen EP or --connect EP (or transport.listen/connect)"
        )
    protos = [parse_endpoint(bare_endpoint(ep), ("tcp", "udp", "tls", "quic"))[0] for ep in listen + connect]
    for ep, proto in zip(listen + connect, protos, strict=True):
        if cfg.security.tls and proto != "tls":
            raise ConfigError(f"endpoint {ep}: security.tls is on, so use tls/HOST:PORT")
        if options.insecure and proto in ("tls", "quic"):
            raise ConfigError(f"endpoint {ep}: {proto}/ is always encrypted: not with --insecure (tcp/ or udp/)")
    return listen, connect, protos[0]


def _open_link(
    role: str, cfg: Config, spec: MapSpec, session: str, listen: list[str], connect: list[str], security: LinkSecurity
) -> Link:
    """The role's Zenoh session, its announcement answerable, its start's timeouts set to the link."""
    from telehaptic.link.transport import Link  # loads Zenoh: only in a role process

    if os.environ.get("RUST_LOG"):  # Zenoh's own log, to the role's stderr (its .log under `run`)
        import zenoh  # loaded by Link just above: named here for its log only

        zenoh.try_init_log_from_env()
    hello = encode_announcement(announcement(cfg, spec, role, session))
    protocol = spoken_protocol(listen + connect)
    delay_s, jitter_s = cfg.link.delay_s, cfg.link.jitter_ms / 1000.0
    # Zenoh's lease only: the session's record, the peer's presence and the node's limits
    # keep the configured one (a peer unheard for it is absent; the robot waits)
    zenoh_lease_ms = lease_for(delay_s, jitter_s, cfg.transport.lease_ms, protocol)
    link = Link(
        session,
        role,
        listen,
        connect,
        dataclasses.replace(cfg.transport, lease_ms=zenoh_lease_ms),
        cfg.security,
        guard=security,
        hello=hello,
        open_timeout_ms=open_timeout_for(delay_s, jitter_s, protocol),
    )
    # the handshakes' round trips (the link's own, Zenoh's two, the announcement), with room
    link.start_timeout_s = 3.0 + 2.0 * (3 + LINK_ROUND_TRIPS.get(protocol, 0)) * cfg.link.delay_s
    link.rematch_after_s = 1.0 + 2.0 * cfg.link.delay_s  # an interest's answer: a round trip, with room
    return link


def _role_telemetry(options: RoleOptions, cfg: Config, spec: MapSpec, algorithm: str, session: str) -> Telemetry | None:
    """The role's part of the session recording: --rrd FILE and/or --viewer ADDR, on the
    wall clock, with a recording id both roles share (default: from the session id)."""
    role = options.role
    if options.viewer == "spawn":
        raise ConfigError(f"{role}: --viewer needs the address of a running viewer (HOST:PORT)")
    url = check_reachable(parse_viewer_address(options.viewer), role) if options.viewer else None
    if not options.rrd and url is None:
        return None
    from telehaptic.telemetry.handoff import WALL_TIME, Sinks, Telemetry  # Rerun loads in its writer

    sinks = Sinks(Path(options.rrd) if options.rrd else None, url)
    rid = options.recording_id or f"telehaptic-{session}"
    return Telemetry(sinks, rid, role, cfg, spec, WALL_TIME, algorithm, with_map=(role == "slave"))
