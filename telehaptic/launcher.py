"""`telehaptic run` and the single-role commands (slave, master, netem)."""

from __future__ import annotations

import json
import os
import secrets
import shutil
import signal
import socket
import subprocess
import sys
import threading
import time
from datetime import datetime
from pathlib import Path
from typing import Any

from telehaptic.common.errors import ConfigError

ROLE_ORDER = ("netem", "slave", "master")
PEER_GRACE_S = 45.0       # beyond the time limit: waiting for the peers, writing reports


def parse_endpoint(text: str, protocols: tuple[str, ...] = ("tcp", "udp")) -> tuple[str, str, int]:
    """`tcp/10.0.0.2:7447` or `udp/[::1]:7447` (or `tls/...` for a role) -> (protocol, host, port)."""
    proto, sep, rest = text.partition("/")
    host, colon, port = rest.rpartition(":")
    if not sep or proto not in protocols or not colon or not port.isdigit() or not host:
        raise ConfigError(f"endpoint {text!r}: expected " + " or ".join(f"{p}/HOST:PORT" for p in protocols))
    return proto, host.strip("[]"), int(port)


def free_port(kind: int) -> int:
    with socket.socket(socket.AF_INET, kind) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


# --- the netem role ----------------------------------------------------------------

def run_netem(args: Any) -> int:
    from telehaptic.netem.model import GilbertElliott, LinkParams
    from telehaptic.netem.relay import Relay, serve_control

    if len(args.listen) != 1 or len(args.forward) != 1:
        raise ConfigError("netem needs exactly one --listen EP and one --forward EP")
    proto, lhost, lport = parse_endpoint(args.listen[0])
    fproto, fhost, fport = parse_endpoint(args.forward[0])
    if proto != fproto:
        raise ConfigError(f"--listen is {proto} but --forward is {fproto}")
    burst = None
    if args.burst:
        try:
            p_gb, p_bg = (float(x) for x in args.burst.split(","))
            burst = GilbertElliott(p_gb, p_bg)
        except ValueError as exc:
            raise ConfigError(f"--burst {args.burst}: expected P_GB,P_BG in [0, 1] ({exc})") from None
    try:
        base = LinkParams(delay_s=args.delay_ms / 1000.0, jitter_s=args.jitter_ms / 1000.0, loss=args.loss,
                           burst=burst, duplicate=args.duplicate, rate_bps=args.rate_bps)
    except ValueError as exc:
        raise ConfigError(str(exc)) from None
    relay = Relay(proto, (lhost, lport), (fhost, fport), {"m2s": base, "s2m": base}, args.seed).start()
    stop = threading.Event()
    for sig in (signal.SIGTERM, signal.SIGINT):
        signal.signal(sig, lambda *_: stop.set())
    ctl = None
    if args.control:
        chost, _, cport = args.control.rpartition(":")
        ctl = serve_control(relay, chost or "127.0.0.1", int(cport), stop)
    from telehaptic.files import write_atomically

    def report() -> None:
        if args.report:
            st = relay.stats()
            write_atomically(args.report, json.dumps({"role": "netem", "transport": proto, "directions":
                                                      {d: st[d] for d in ("m2s", "s2m")},
                                                      "connections": st["connections"]}) + "\n")
    last = time.monotonic()
    while not stop.wait(0.5):
        if time.monotonic() - last >= args.report_every_s:
            last = time.monotonic()
            report()
            st = relay.stats()
            print(f"netem: m2s {st['m2s']['bytes_out']} B / {st['m2s']['packets_out']} pkts, "
                  f"s2m {st['s2m']['bytes_out']} B / {st['s2m']['packets_out']} pkts", file=sys.stderr, flush=True)
    time.sleep(max(args.delay_ms / 1000.0, 0.05) + 0.05)   # let what is in flight leave
    report()
    relay.close()
    if ctl is not None:
        ctl.close()
    return 0


# --- the slave and master roles ------------------------------------------------------

def run_role(role: str, args: Any) -> int:
    from telehaptic.session import session_from_args
    from telehaptic.roles import run_master, run_slave
    from telehaptic.transport import Link

    cfg, opts, spec = session_from_args(args, distributed=True)
    t = cfg.transport
    listen = list(args.listen) or list(t.listen)
    connect = list(args.connect) or list(t.connect)
    if not listen and not connect:
        raise ConfigError(f"{role}: no endpoint: give --listen EP or --connect EP (or transport.listen/connect)")
    for ep in listen + connect:
        proto = parse_endpoint(ep, ("tcp", "udp", "tls"))[0]
        if (proto == "tls") != cfg.security.tls:
            raise ConfigError(f"endpoint {ep}: security.tls is {'on' if cfg.security.tls else 'off'}, so use "
                              f"{'tls' if cfg.security.tls else 'tcp or udp'}/HOST:PORT")
    session = args.session or t.session
    tel = _role_telemetry(role, args, cfg, opts, spec, session)
    if os.environ.get("RUST_LOG"):         # Zenoh's own log, to the role's stderr (its .log under `run`)
        import zenoh
        zenoh.try_init_log_from_env()
    from telehaptic.agreement import announcement, encode_announcement
    hello = encode_announcement(announcement(cfg, spec, role, session))
    link = Link(session, role, listen, connect, t, cfg.security, hello=hello)
    try:
        if role == "slave":
            return run_slave(opts, cfg, spec, link, args.report, tel)
        return run_master(opts, cfg, link, args.report, tel)
    finally:
        link.close()
        if tel is not None:
            tel.close()


def _role_telemetry(role: str, args: Any, cfg, opts, spec, session: str):
    """The role's part of the session recording: --rrd FILE and/or --viewer ADDR, on the
    wall clock, with a recording id both roles share (default: from the session id)."""
    from telehaptic.viewer import check_reachable, parse_viewer_address

    if args.viewer == "spawn":
        raise ConfigError(f"{role}: --viewer needs the address of a running viewer (HOST:PORT)")
    url = check_reachable(parse_viewer_address(args.viewer), role) if args.viewer else None
    if not args.rrd and url is None:
        return None
    from telehaptic.telemetry import WALL_TIME, Sinks, Telemetry          # loads Rerun: only when needed
    sinks = Sinks(Path(args.rrd) if args.rrd else None, url)
    rid = args.recording_id or f"telehaptic-{session}"
    return Telemetry(sinks, rid, role, cfg, spec, WALL_TIME, opts.algorithm,
                     with_map=(role == "slave"))


# --- telehaptic run ------------------------------------------------------------------

def _session_args(args: Any, config_file: Path) -> list[str]:
    """What both roles are started with: the session's merged configuration (one
    file, so that they cannot differ) and the run's name."""
    return ["--config", str(config_file), "--map", args.map, "--algorithm", args.algorithm,
            "--seed", str(args.seed)]


def new_run_dir(root: Path) -> Path:
    stamp = datetime.now().strftime("%Y%m%d-%H%M%S")
    for n in range(100):
        d = root / (stamp if n == 0 else f"{stamp}-{n}")
        try:
            d.mkdir(parents=True)
            return d
        except FileExistsError:
            continue
    raise ConfigError(f"{root}: cannot make a run folder")


def run_session(args: Any) -> int:
    """Slave, relay and master as three OS processes on loopback; merge their reports."""
    from telehaptic.files import write_atomically
    from telehaptic.session import session_from_args
    from telehaptic.configfile import config_toml
    from telehaptic.merge import merge_reports
    from telehaptic.files import load_report

    cfg, opts, spec = session_from_args(args, distributed=True)   # bad input stops here, before any process
    from telehaptic.viewer import open_viewer
    viewer = open_viewer(args.viewer, args.web, args.web_port)
    run_dir = new_run_dir(Path(args.runs_dir))
    proto = args.transport
    if cfg.security.tls and proto != "tcp":
        raise ConfigError("security.tls: TLS runs over TCP; use --transport tcp")
    from telehaptic.transport import check_security
    for role in ("slave", "master"):
        check_security(cfg.security, role)
    zproto = "tls" if cfg.security.tls else proto      # what the roles speak; the relay carries its bytes
    kind = socket.SOCK_STREAM if proto == "tcp" else socket.SOCK_DGRAM
    slave_port, relay_port, control_port = free_port(kind), free_port(kind), free_port(socket.SOCK_STREAM)
    session_id = f"run-{secrets.token_hex(4)}"
    config_file = run_dir / "config.toml"          # the run repeats from its folder: --config config.toml
    write_atomically(str(config_file), config_toml(cfg))
    common = _session_args(args, config_file) + ["--session", session_id, "--recording-id", session_id]
    live = ["--viewer", viewer.grpc_url] if viewer is not None else []
    if args.no_recording and (viewer is not None or args.rrd):
        raise ConfigError("--no-recording: not with --rrd, --viewer or --web")
    exe = [sys.executable, "-m", "telehaptic"]

    def rrd_arg(role: str) -> list[str]:
        return [] if args.no_recording else ["--rrd", str(run_dir / f"{role}.rrd")]
    cmds = {
        "netem": exe + ["netem", "--listen", f"{proto}/127.0.0.1:{relay_port}",
                        "--forward", f"{proto}/127.0.0.1:{slave_port}", "--delay-ms", repr(cfg.link.delay_ms),
                        "--jitter-ms", repr(cfg.link.jitter_ms), "--loss", repr(cfg.link.loss),
                        "--rate-bps", repr(cfg.link.rate_bps), "--seed", str(args.seed),
                        "--control", f"127.0.0.1:{control_port}", "--report", str(run_dir / "netem.json")],
        "slave": exe + ["slave", *common, "--listen", f"{zproto}/127.0.0.1:{slave_port}",
                        "--report", str(run_dir / "slave.json"), *rrd_arg("slave"), *live],
        "master": exe + ["master", *common, "--connect", f"{zproto}/127.0.0.1:{relay_port}",
                         "--report", str(run_dir / "master.json"), *rrd_arg("master"), *live],
    }
    (run_dir / "ports.json").write_text(json.dumps({"slave": slave_port, "relay": relay_port,
                                                    "control": control_port, "session": session_id}) + "\n")
    procs: dict[str, subprocess.Popen] = {}
    message = None
    role_env = {"NO_COLOR": "1", **os.environ}          # the logs are files: no colour codes (RUST_LOG)
    try:
        for role in ROLE_ORDER:
            log = open(run_dir / f"{role}.log", "w")
            procs[role] = subprocess.Popen(cmds[role], stdout=log, stderr=subprocess.STDOUT,
                                           stdin=subprocess.DEVNULL, env=role_env)
            if role == "netem":
                time.sleep(0.2)
        (run_dir / "pids.json").write_text(json.dumps({r: p.pid for r, p in procs.items()}) + "\n")
        deadline = time.monotonic() + cfg.session.time_limit_s + PEER_GRACE_S
        while procs["slave"].poll() is None:
            for role in ("netem", "master"):
                code = procs[role].poll()
                if code is not None and message is None:
                    message = f"the {role} process ended early (exit {code}); stopping the session"
            if message and procs["slave"].poll() is None:
                # The slave notices a lost master by itself (liveliness, watchdog: the robot
                # stops at once) and waits transport.peer_timeout_s for it; give it that.
                try:
                    procs["slave"].wait(timeout=cfg.transport.peer_timeout_s + 5.0)
                except subprocess.TimeoutExpired:
                    procs["slave"].terminate()
                break
            if time.monotonic() > deadline:
                message = "the session overran its time limit; stopping it"
                procs["slave"].terminate()
                break
            time.sleep(0.1)
        procs["slave"].wait(timeout=10.0)
        if procs["master"].poll() is None:      # the session is over: the master ends now
            procs["master"].send_signal(signal.SIGTERM)
        try:
            procs["master"].wait(timeout=10.0)
        except subprocess.TimeoutExpired:
            procs["master"].terminate()
    except KeyboardInterrupt:
        message = "interrupted"
    finally:
        for role in ("master", "slave", "netem"):
            p = procs.get(role)
            if p is not None and p.poll() is None:
                p.send_signal(signal.SIGTERM)
        for p in procs.values():
            try:
                p.wait(timeout=5.0)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()
    slave_rep = load_report(run_dir / "slave.json")
    if slave_rep is None:
        print(f"telehaptic run: the slave left no report; logs in {run_dir}", file=sys.stderr)
        return 1
    summary = merge_reports(cfg, opts, slave_rep,
                            load_report(run_dir / "master.json"), load_report(run_dir / "netem.json"))
    summary["transport"] = proto
    summary["run_dir"] = str(run_dir)
    recording = None if args.no_recording else merge_recordings(run_dir)
    if recording is not None:
        summary["recording"] = str(recording)
        if args.rrd:
            try:
                shutil.copyfile(recording, args.rrd)
            except OSError as exc:
                print(f"telehaptic run: could not copy the recording to {args.rrd}: {exc.strerror}", file=sys.stderr)
    from telehaptic.summary import summary_table
    write_atomically(str(run_dir / "summary.json"), json.dumps(summary, indent=2) + "\n")
    if args.json:
        write_atomically(args.json, json.dumps(summary, indent=2) + "\n")
    if args.json != "-":
        sys.stdout.write(summary_table(summary))
        w = summary.get("wire")
        if w:
            sys.stdout.write(f"  wire ({proto}, through the relay): m2s {w['m2s_bytes']} B ({w['m2s_bytes_per_s']:.0f} B/s), "
                             f"s2m {w['s2m_bytes']} B ({w['s2m_bytes_per_s']:.0f} B/s)\n")
        loops = summary["loops"]
        for role in ("slave", "master"):
            lp = loops.get(role) or {}
            if lp.get("period_ms"):
                sys.stdout.write(f"  {role} loop: p50 {lp['period_ms']['p50']:.3f} ms, p99 {lp['period_ms']['p99']:.3f} ms, "
                                 f"max {lp['period_ms']['max']:.3f} ms, {lp['overruns']} overruns\n")
        sys.stdout.write(f"  saved in {run_dir}\n")
    status = 0
    if slave_rep["outcome"] == "aborted" or message:
        print(f"telehaptic run: {message or slave_rep['reason']}; "
              f"the slave's data up to then is in {run_dir}", file=sys.stderr)
        status = 130 if message == "interrupted" else 1
    if viewer is not None and viewer.web_url and message != "interrupted":
        from telehaptic.viewer import serve_until_interrupted
        serve_until_interrupted(viewer)
    elif viewer is not None:
        viewer.stop()
    return status


def merge_recordings(run_dir: Path) -> Path | None:
    """session.rrd: the slave's and the master's recordings (each logs the channel its
    node observes: forward on the slave, backward on the master), merged with
    `rerun rrd merge`."""
    from telehaptic.viewer import rerun_executable

    parts = [run_dir / f"{r}.rrd" for r in ("slave", "master") if (run_dir / f"{r}.rrd").is_file()]
    if not parts:
        print(f"telehaptic run: no recording was written (see the logs in {run_dir})", file=sys.stderr)
        return None
    target = run_dir / "session.rrd"
    tmp = run_dir / ".session.rrd.tmp"
    try:
        done = subprocess.run([rerun_executable(), "rrd", "merge", *map(str, parts), "-o", str(tmp)],
                              capture_output=True, text=True, timeout=300)
        if done.returncode != 0 or not tmp.is_file():
            raise RuntimeError(done.stderr.strip().splitlines()[-1] if done.stderr.strip() else "rrd merge failed")
        os.replace(tmp, target)
        return target
    except Exception as exc:  # noqa: BLE001 - a telemetry failure is reported once; the session's data stays
        tmp.unlink(missing_ok=True)
        print(f"telehaptic run: could not merge the recordings ({exc}); the roles' files are in {run_dir}",
              file=sys.stderr)
        return None

