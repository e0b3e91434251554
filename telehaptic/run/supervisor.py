"""`telehaptic run`: slave, relay and master as three OS processes on loopback, watched
until the session ends; their reports merged into the run summary."""

from __future__ import annotations

import dataclasses
import json
import os
import secrets
import signal
import socket
import subprocess
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from functools import partial
from pathlib import Path
from types import FrameType
from typing import Any

from telehaptic.chatter import SAY
from telehaptic.common.errors import ConfigError
from telehaptic.configfile import Config, config_toml
from telehaptic.files import check_free_space, write_atomically
from telehaptic.lifecycle import child_env
from telehaptic.link.endpoints import free_port
from telehaptic.link.pairing import make_pairing
from telehaptic.link.security import check_security
from telehaptic.link.start import start_wait_s
from telehaptic.person.inputs import PEOPLE, InputFiles, check_terminal, replay_of
from telehaptic.run.ending import finish
from telehaptic.run.netem_role import make_secret_file
from telehaptic.run.options import RunOptions
from telehaptic.run.progress import ProgressLine, wants_progress
from telehaptic.run.run_dir import new_run_dir
from telehaptic.session import ConfigSources, SessionOptions, load_session
from telehaptic.telemetry.viewer import open_viewer

ROLE_ORDER = ("netem", "slave", "master")
PEER_GRACE_S = 45.0  # beyond the time limit: waiting for the peers, writing reports


def _session_args(opts: SessionOptions, config_file: Path) -> list[str]:
    """What both roles are started with: the session's merged configuration (one
    file, so that they cannot differ), the profile it was merged from, and the run's name."""
    named = ["--profile", opts.profile, "--map", opts.map, "--algorithm", opts.algorithm, "--seed", str(opts.seed)]
    return ["--config", str(config_file), *named]


def end_within(proc: subprocess.Popen, timeout_s: float) -> bool:
    """Wait for a role that was told to end (or ended); kill it when it has not within
    timeout_s. False: it was killed. A UDP start at 1 s, 30 ms of jitter and 1 % loss (three
    at once) had a slave that logged nothing after its first line and did not end in the
    10 s after SIGTERM: the wait's TimeoutExpired ended `run` as an internal error."""
    try:
        proc.wait(timeout=timeout_s)
        return True
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait()
        return False


def _interrupt(signum: int, _frame: FrameType | None) -> None:
    raise KeyboardInterrupt(signal.Signals(signum).name)


def _input_args(inputs: InputFiles) -> list[str]:
    """The person's input files, for the master (absolute: the roles may start elsewhere)."""
    out = []
    for flag, path in (("--record-input", inputs.record), ("--replay-input", inputs.replay)):
        if path:
            out += [flag, os.path.abspath(path)]
    return out


BUSY = "Address already in use"  # EADDRINUSE as the relay and Zenoh report it
START_ATTEMPTS = 3  # a port another process took between our pick and the role's bind


@dataclass(frozen=True)
class Ports:
    """The loopback ports of one start of a session: the slave's listener, the relay's, the
    relay's control port."""

    slave: int
    relay: int
    control: int

    @classmethod
    def pick(cls, kind: int) -> Ports:
        return cls(free_port(kind), free_port(kind), free_port(socket.SOCK_STREAM))


def _commands(
    run: RunOptions, seed: int, cfg: Config, run_dir: Path, ports: Ports, common: list[str], live: list[str]
) -> dict[str, list[str]]:
    """The three roles' command lines: the relay between the master's dial and the slave's listener."""
    proto = run.transport
    zproto = "tls" if cfg.security.tls else proto  # what the roles speak; the relay carries its bytes
    exe = [sys.executable, "-m", "telehaptic"]

    def rrd_arg(role: str) -> list[str]:
        return [] if run.no_recording else ["--rrd", str(run_dir / f"{role}.rrd")]

    link = cfg.link
    netem = ["netem", "--listen", f"{proto}/127.0.0.1:{ports.relay}", "--forward", f"{proto}/127.0.0.1:{ports.slave}"]
    netem += ["--delay-ms", repr(link.delay_ms), "--jitter-ms", repr(link.jitter_ms), "--loss", repr(link.loss)]
    netem += ["--rate-bps", repr(link.rate_bps), "--seed", str(seed)]
    netem += ["--control", f"127.0.0.1:{ports.control}", "--control-secret-file", str(run_dir / "control.secret")]
    netem += ["--report", str(run_dir / "netem.json"), "--report-every-s", "1"]  # the progress line's bytes/s
    slave = ["slave", *common, "--listen", f"{zproto}/127.0.0.1:{ports.slave}", "--report", str(run_dir / "slave.json")]
    slave += ["--progress-file", str(run_dir / "progress.json"), *rrd_arg("slave"), *live]
    master = [
        "master",
        *common,
        "--connect",
        f"{zproto}/127.0.0.1:{ports.relay}",
        "--report",
        str(run_dir / "master.json"),
    ]
    master += [*rrd_arg("master"), *live, *_input_args(run.inputs)]
    return {"netem": exe + netem, "slave": exe + slave, "master": exe + master}


def _launch(
    cmds: dict[str, list[str]], run_dir: Path, person: bool, env: dict[str, str]
) -> dict[str, subprocess.Popen]:
    """The roles started, relay first; pids.json names them."""
    procs: dict[str, subprocess.Popen] = {}
    for role in ROLE_ORDER:
        log = open(run_dir / f"{role}.log", "w")
        if person and role == "master":  # the panel on this terminal, the role's lines in its log
            procs[role] = subprocess.Popen(cmds[role], stderr=log, env=env)
        else:  # with a person at the terminal, out of its Ctrl-C (a process group of their own)
            procs[role] = subprocess.Popen(
                cmds[role],
                stdout=log,
                stderr=subprocess.STDOUT,
                stdin=subprocess.DEVNULL,
                env=env,
                start_new_session=person,
            )
        if role == "netem":
            time.sleep(0.2)
    (run_dir / "pids.json").write_text(json.dumps({r: p.pid for r, p in procs.items()}) + "\n")
    return procs


def lost_its_port(role: str, code: int | None, run_dir: Path) -> bool:
    """The role could not listen because another process took its port since we picked it
    (exit 2 and EADDRINUSE in its log): the session starts again on other ports."""
    if role not in ("netem", "slave") or code != 2:
        return False
    try:
        return BUSY in (run_dir / f"{role}.log").read_text(errors="replace")
    except OSError:
        return False


def _stop_all(procs: dict[str, subprocess.Popen]) -> None:
    """Every role still running told to end (SIGTERM), then waited for (killed after 5 s)."""
    for role in ("master", "slave", "netem"):
        p = procs.get(role)
        if p is not None and p.poll() is None:
            p.send_signal(signal.SIGTERM)
    for p in procs.values():
        end_within(p, 5.0)


def _watch(procs: dict[str, subprocess.Popen], cfg: Config, run_dir: Path, shown: ProgressLine | None) -> str | None:
    """Until the slave ends: what went wrong (a role that ended early, an overrun), or None."""
    deadline = (
        time.monotonic() + cfg.session.time_limit_s + PEER_GRACE_S + start_wait_s(cfg) - cfg.transport.peer_timeout_s
    )
    while procs["slave"].poll() is None:
        if shown is not None:
            shown.poll(time.monotonic())
        ended = [(role, code) for role in ("netem", "master") if (code := procs[role].poll()) is not None]
        if ended:
            role, code = ended[0]
            if lost_its_port(role, code, run_dir):
                return None
            return _slave_after(procs["slave"], role, code, cfg.transport.peer_timeout_s)
        if time.monotonic() > deadline:
            procs["slave"].terminate()
            return "the session overran its time limit; stopping it"
        time.sleep(0.1)
    return None


def _slave_after(slave: subprocess.Popen, role: str, code: int, peer_timeout_s: float) -> str | None:
    """The slave notices a lost master by itself (liveliness, watchdog: the robot stops at
    once) and waits peer_timeout_s for it; it gets that. A master that ended well (exit 0)
    heard the session end (the slave's goal, a person's quit) while the slave was still
    writing its data: the slave's own outcome then says how the session ended."""
    try:
        slave.wait(timeout=peer_timeout_s + 5.0)
    except subprocess.TimeoutExpired:
        slave.terminate()
        return f"the {role} process ended early (exit {code}); stopping the session"
    if role == "master" and code == 0:
        return None
    return f"the {role} process ended early (exit {code}); stopping the session"


def _refuse_before_start(run: RunOptions, cfg: Config) -> None:
    """What would stop the session, refused before any process or folder exists."""
    # a recording takes ~0.35 MB per second of session (BENCHMARKS.md): refuse a disk that
    # cannot hold it before anything starts (a disk that fills mid-session loses the results)
    need = 1_000_000 if run.no_recording else 2_000_000 + int(400_000 * cfg.session.time_limit_s)
    hint = "free space, choose another --runs-dir" + ("" if run.no_recording else ", or pass --no-recording")
    check_free_space(Path(run.runs_dir), need, "a session of this time limit", hint)
    if cfg.security.tls and run.transport != "tcp":
        raise ConfigError("security.tls: TLS runs over TCP; use --transport tcp")
    if cfg.security.tls and run.insecure:
        raise ConfigError("--insecure: not with security.tls (the section's files)")
    for role in ("slave", "master"):
        check_security(cfg.security, role)
    if run.no_recording and (run.viewer.asked or run.rrd):
        raise ConfigError("--no-recording: not with --rrd, --viewer or --web")


def run_session(run: RunOptions, request: SessionOptions, sources: ConfigSources) -> int:
    """Slave, relay and master as three OS processes on loopback; merge their reports."""
    request = dataclasses.replace(request, operator=run.inputs.operator(request.operator))
    cfg, opts, _ = load_session(request, sources, distributed=True)  # bad input stops here, before any process
    person = cfg.operator.kind in PEOPLE  # the master takes this terminal
    check_terminal(cfg.operator.kind)
    replay_of(cfg.operator.kind, run.inputs)  # read here too: a bad recording is one line before anything starts
    _refuse_before_start(run, cfg)
    viewer = open_viewer(run.viewer)
    run_dir = new_run_dir(Path(run.runs_dir))  # refused input has stopped above: no empty run folder
    session_id = f"run-{secrets.token_hex(4)}"
    make_secret_file(str(run_dir / "control.secret"))  # the relay's control port takes commands with it only
    config_file = run_dir / "config.toml"  # the run repeats from its folder: --config config.toml
    write_atomically(str(config_file), config_toml(cfg))
    common = _session_args(opts, config_file) + ["--session", session_id, "--recording-id", session_id]
    common += _security_args(run, cfg, run_dir)
    live = ["--viewer", viewer.grpc_url] if viewer is not None else []
    cmds = partial(_commands, run, opts.seed, cfg, run_dir, common=common, live=live)
    procs: dict[str, subprocess.Popen] = {}
    message = None
    previous = _take_signals(person)
    # the progress line on a terminal only; a person has the panel
    shown = None
    if wants_progress(sys.stderr) and not person:
        shown = ProgressLine(sys.stderr, run_dir / "progress.json", run_dir / "netem.json")
    try:
        message = _start_and_watch(procs, cmds, run.transport, cfg, run_dir, session_id, person, shown)
        if not end_within(procs["slave"], 10.0):
            message = f"{message or 'stopping the session'}; the slave did not end when told to and was killed"
        if procs["master"].poll() is None:  # the session is over: the master ends now
            procs["master"].send_signal(signal.SIGTERM)
        end_within(procs["master"], 10.0)
    except KeyboardInterrupt:
        message = "interrupted"
    finally:
        if shown is not None:
            shown.clear()
        (run_dir / "progress.json").unlink(missing_ok=True)  # a display's state, not a result
        for sig, handler in previous.items():
            signal.signal(sig, handler)
        _stop_all(procs)
    return finish(run, cfg, opts, run_dir, message, viewer)


def _security_args(run: RunOptions, cfg: Config, run_dir: Path) -> list[str]:
    """The roles' credentials: a pairing made for this run alone (session.pair, 0600, in the
    run folder; deleted by nobody: the run repeats from its folder), none with --insecure,
    or the [security] section's files (in the config both read)."""
    if run.insecure:
        return ["--insecure"]
    if cfg.security.tls:
        return []
    pair_file = run_dir / "session.pair"
    make_pairing(pair_file)
    return ["--pair", str(pair_file)]


def _take_signals(person: bool) -> dict[signal.Signals, Any]:
    """SIGTERM and SIGHUP end the session as Ctrl-C does: the roles are stopped, what they
    wrote is merged into the summary. Ctrl-C too, explicitly: a shell without job control
    starts a background `run` with SIGINT ignored, and Python then leaves it so (`kill -INT`
    ran the session to its goal). With a person, Ctrl-C is the person's quit, the master's to
    handle: the robot stops first. The handlers before, to put back."""
    previous = {sig: signal.signal(sig, _interrupt) for sig in (signal.SIGTERM, signal.SIGHUP)}
    previous[signal.SIGINT] = signal.signal(signal.SIGINT, (lambda *_: None) if person else _interrupt)
    return previous


def _start_and_watch(
    procs: dict[str, subprocess.Popen],
    cmds: Callable[[Ports], dict[str, list[str]]],
    transport: str,
    cfg: Config,
    run_dir: Path,
    session_id: str,
    person: bool,
    shown: ProgressLine | None,
) -> str | None:
    """The roles started (into `procs`) and watched until the slave ends; started again on
    other ports when another process took one between the pick and the bind. What went wrong."""
    kind = socket.SOCK_STREAM if transport == "tcp" else socket.SOCK_DGRAM
    # the logs are files: no colour codes (RUST_LOG); the roles end with `run` (lifecycle.py)
    role_env = child_env({"NO_COLOR": "1", **os.environ})
    secret_file = str(run_dir / "control.secret")
    for attempt in range(1, START_ATTEMPTS + 1):
        ports = Ports.pick(kind)
        named = {"slave": ports.slave, "relay": ports.relay, "control": ports.control, "session": session_id}
        # whole or not at all: a reader polling for the file never sees it half written
        write_atomically(str(run_dir / "ports.json"), json.dumps(named | {"control_secret_file": secret_file}) + "\n")
        procs.clear()
        procs.update(_launch(cmds(ports), run_dir, person, role_env))
        message = _watch(procs, cfg, run_dir, shown)
        taken = [r for r in ("netem", "slave") if lost_its_port(r, procs[r].poll(), run_dir)]
        if not taken:
            return message
        if attempt == START_ATTEMPTS:
            return f"another process took the {taken[0]}'s port at each of {START_ATTEMPTS} starts"
        _stop_all(procs)
        for role in ROLE_ORDER:
            (run_dir / f"{role}.json").unlink(missing_ok=True)
        SAY.info(f"telehaptic run: another process took the {taken[0]}'s port; starting again on other ports")
    return None
