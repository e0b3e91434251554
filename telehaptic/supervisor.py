"""`telehaptic run`: slave, relay and master as three OS processes on loopback, watched
until the session ends; their reports merged into the run summary."""

from __future__ import annotations

import json
import os
import secrets
import shutil
import signal
import socket
import subprocess
import sys
import time
from datetime import datetime
from pathlib import Path
from typing import Any

from telehaptic.common.errors import ConfigError

from .chatter import SAY
from .endpoints import free_port
from .recordings import merge_recordings
from .start import start_wait_s

ROLE_ORDER = ("netem", "slave", "master")
PEER_GRACE_S = 45.0  # beyond the time limit: waiting for the peers, writing reports


def _session_args(args: Any, config_file: Path) -> list[str]:
    """What both roles are started with: the session's merged configuration (one
    file, so that they cannot differ), the profile it was merged from, and the run's name."""
    named = ["--profile", args.profile, "--map", args.map, "--algorithm", args.algorithm, "--seed", str(args.seed)]
    return ["--config", str(config_file), *named]


def new_run_dir(root: Path) -> Path:
    """root/<timestamp>/, new; root/latest then points at it (point_latest)."""
    stamp = datetime.now().strftime("%Y%m%d-%H%M%S")
    for n in range(100):
        d = root / (stamp if n == 0 else f"{stamp}-{n}")
        try:
            d.mkdir(parents=True)
        except FileExistsError:
            continue
        point_latest(root, d)
        return d
    raise ConfigError(f"{root}: cannot make a run folder")


LATEST = "latest"


def point_latest(root: Path, run_dir: Path) -> None:
    """root/latest, a relative symbolic link, now points at run_dir (swapped in one rename, so a
    reader sees the old run or the new, never none). A `latest` that is not a link is the
    user's own and is left alone."""
    link = root / LATEST
    if link.exists() and not link.is_symlink():
        return
    tmp = root / f".{LATEST}-{os.getpid()}"
    tmp.unlink(missing_ok=True)
    try:
        tmp.symlink_to(run_dir.name)
        os.replace(tmp, link)
    except OSError:  # a file system without links: the run folder is named in the output anyway
        tmp.unlink(missing_ok=True)


def saved_in(root: Path, run_dir: Path) -> str:
    """The run's last line: where its files are, and `latest` when it points there."""
    link = root / LATEST
    also = f" (also {link})" if link.is_symlink() and link.resolve() == run_dir.resolve() else ""
    return f"  saved in {run_dir}{also}\n"


def _write_summary(summary: dict[str, Any], run_dir: Path, json_path: str | None) -> str | None:
    """summary.json in the run folder, and --json; what could not be written, or None."""
    from telehaptic.files import UsageError, write_atomically

    text = json.dumps(summary, indent=2) + "\n"
    try:
        write_atomically(str(run_dir / "summary.json"), text)
        if json_path:
            write_atomically(json_path, text)
    except UsageError as exc:
        return str(exc)
    return None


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


def _interrupt(signum: int, _frame: Any) -> None:
    raise KeyboardInterrupt(signal.Signals(signum).name)


def _input_args(args: Any) -> list[str]:
    """The person's input files, for the master (absolute: the roles may start elsewhere)."""
    out = []
    for flag, path in (("--record-input", args.record_input), ("--replay-input", args.replay_input)):
        if path:
            out += [flag, os.path.abspath(path)]
    return out


def run_session(args: Any) -> int:
    """Slave, relay and master as three OS processes on loopback; merge their reports."""
    from telehaptic.configfile import config_toml
    from telehaptic.files import check_free_space, load_report, write_atomically
    from telehaptic.lifecycle import child_env
    from telehaptic.merge import merge_reports
    from telehaptic.netem_role import make_secret_file
    from telehaptic.person import PEOPLE, check_terminal, input_options, replay_of
    from telehaptic.progress import ProgressLine, wants_progress
    from telehaptic.session import session_from_args

    input_options(args)
    cfg, opts, spec = session_from_args(args, distributed=True)  # bad input stops here, before any process
    person = cfg.operator.kind in PEOPLE  # the master takes this terminal
    check_terminal(cfg.operator.kind)
    replay_of(cfg.operator.kind, args)  # read here too: a bad recording is one line before anything starts
    from telehaptic.viewer import open_viewer

    # a recording takes ~0.35 MB per second of session (BENCHMARKS.md): refuse a disk that
    # cannot hold it before anything starts (a disk that fills mid-session loses the results)
    need = 1_000_000 if args.no_recording else 2_000_000 + int(400_000 * cfg.session.time_limit_s)
    hint = "free space, choose another --runs-dir" + ("" if args.no_recording else ", or pass --no-recording")
    check_free_space(Path(args.runs_dir), need, "a session of this time limit", hint)
    proto = args.transport
    if cfg.security.tls and proto != "tcp":
        raise ConfigError("security.tls: TLS runs over TCP; use --transport tcp")
    from telehaptic.transport import check_security

    for role in ("slave", "master"):
        check_security(cfg.security, role)
    if args.no_recording and (args.viewer is not None or args.web or args.rrd):
        raise ConfigError("--no-recording: not with --rrd, --viewer or --web")
    viewer = open_viewer(args.viewer, args.web, args.web_port, args.web_bind, args.web_grpc_port)
    run_dir = new_run_dir(Path(args.runs_dir))  # refused input has stopped above: no empty run folder
    zproto = "tls" if cfg.security.tls else proto  # what the roles speak; the relay carries its bytes
    kind = socket.SOCK_STREAM if proto == "tcp" else socket.SOCK_DGRAM
    slave_port, relay_port, control_port = free_port(kind), free_port(kind), free_port(socket.SOCK_STREAM)
    session_id = f"run-{secrets.token_hex(4)}"
    secret_file = run_dir / "control.secret"  # the relay's control port takes commands with it only
    make_secret_file(str(secret_file))
    config_file = run_dir / "config.toml"  # the run repeats from its folder: --config config.toml
    write_atomically(str(config_file), config_toml(cfg))
    common = _session_args(args, config_file) + ["--session", session_id, "--recording-id", session_id]
    live = ["--viewer", viewer.grpc_url] if viewer is not None else []
    exe = [sys.executable, "-m", "telehaptic"]

    def rrd_arg(role: str) -> list[str]:
        return [] if args.no_recording else ["--rrd", str(run_dir / f"{role}.rrd")]

    cmds = {
        "netem": exe
        + [
            "netem",
            "--listen",
            f"{proto}/127.0.0.1:{relay_port}",
            "--forward",
            f"{proto}/127.0.0.1:{slave_port}",
            "--delay-ms",
            repr(cfg.link.delay_ms),
            "--jitter-ms",
            repr(cfg.link.jitter_ms),
            "--loss",
            repr(cfg.link.loss),
            "--rate-bps",
            repr(cfg.link.rate_bps),
            "--seed",
            str(args.seed),
            "--control",
            f"127.0.0.1:{control_port}",
            "--control-secret-file",
            str(secret_file),
            "--report",
            str(run_dir / "netem.json"),
            "--report-every-s",
            "1",  # the progress line's bytes per second
        ],
        "slave": exe
        + [
            "slave",
            *common,
            "--listen",
            f"{zproto}/127.0.0.1:{slave_port}",
            "--report",
            str(run_dir / "slave.json"),
            "--progress-file",
            str(run_dir / "progress.json"),
            *rrd_arg("slave"),
            *live,
        ],
        "master": exe
        + [
            "master",
            *common,
            "--connect",
            f"{zproto}/127.0.0.1:{relay_port}",
            "--report",
            str(run_dir / "master.json"),
            *rrd_arg("master"),
            *live,
            *_input_args(args),
        ],
    }
    ports = {"slave": slave_port, "relay": relay_port, "control": control_port, "session": session_id}
    (run_dir / "ports.json").write_text(json.dumps(ports | {"control_secret_file": str(secret_file)}) + "\n")
    procs: dict[str, subprocess.Popen] = {}
    message = None
    # the logs are files: no colour codes (RUST_LOG); the roles end with `run` (lifecycle.py)
    role_env = child_env({"NO_COLOR": "1", **os.environ})
    # SIGTERM and SIGHUP end the session as Ctrl-C does: the roles are stopped, what they
    # wrote is merged into the summary
    previous = {sig: signal.signal(sig, _interrupt) for sig in (signal.SIGTERM, signal.SIGHUP)}
    # Ctrl-C too, explicitly: a shell without job control starts a background `run` with
    # SIGINT ignored, and Python then leaves it so (`kill -INT` ran the session to its goal).
    # With a person, Ctrl-C is the person's quit, the master's to handle: the robot stops first.
    previous[signal.SIGINT] = signal.signal(signal.SIGINT, (lambda *_: None) if person else _interrupt)
    shown = ProgressLine(sys.stderr, run_dir / "progress.json", run_dir / "netem.json")
    show = wants_progress(sys.stderr) and not person  # on a terminal only; a person has the panel
    try:
        for role in ROLE_ORDER:
            log = open(run_dir / f"{role}.log", "w")
            if person and role == "master":  # the panel on this terminal, the role's lines in its log
                procs[role] = subprocess.Popen(cmds[role], stderr=log, env=role_env)
            else:  # with a person at the terminal, out of its Ctrl-C (a process group of their own)
                procs[role] = subprocess.Popen(
                    cmds[role],
                    stdout=log,
                    stderr=subprocess.STDOUT,
                    stdin=subprocess.DEVNULL,
                    env=role_env,
                    start_new_session=person,
                )
            if role == "netem":
                time.sleep(0.2)
        (run_dir / "pids.json").write_text(json.dumps({r: p.pid for r, p in procs.items()}) + "\n")
        deadline = (
            time.monotonic()
            + cfg.session.time_limit_s
            + PEER_GRACE_S
            + start_wait_s(cfg)
            - cfg.transport.peer_timeout_s
        )
        while procs["slave"].poll() is None:
            if show:
                shown.poll(time.monotonic())
            ended = [(role, code) for role in ("netem", "master") if (code := procs[role].poll()) is not None]
            if ended:
                # The slave notices a lost master by itself (liveliness, watchdog: the robot
                # stops at once) and waits transport.peer_timeout_s for it; give it that.
                role, code = ended[0]
                try:
                    procs["slave"].wait(timeout=cfg.transport.peer_timeout_s + 5.0)
                    # a master that ended well heard the session end (the slave's goal, a
                    # person's quit) while the slave was still writing its data: the slave's
                    # own outcome then says how the session ended
                    well = role == "master" and code == 0
                except subprocess.TimeoutExpired:
                    procs["slave"].terminate()
                    well = False
                if not well:
                    message = f"the {role} process ended early (exit {code}); stopping the session"
                break
            if time.monotonic() > deadline:
                message = "the session overran its time limit; stopping it"
                procs["slave"].terminate()
                break
            time.sleep(0.1)
        if not end_within(procs["slave"], 10.0):
            message = f"{message or 'stopping the session'}; the slave did not end when told to and was killed"
        if procs["master"].poll() is None:  # the session is over: the master ends now
            procs["master"].send_signal(signal.SIGTERM)
        end_within(procs["master"], 10.0)
    except KeyboardInterrupt:
        message = "interrupted"
    finally:
        if show:
            shown.clear()
        (run_dir / "progress.json").unlink(missing_ok=True)  # a display's state, not a result
        for sig, handler in previous.items():
            signal.signal(sig, handler)
        for role in ("master", "slave", "netem"):
            p = procs.get(role)
            if p is not None and p.poll() is None:
                p.send_signal(signal.SIGTERM)
        for p in procs.values():
            end_within(p, 5.0)
    slave_rep = load_report(run_dir / "slave.json")
    if slave_rep is None:
        why = f"{message}; " if message else ""
        SAY.error(f"telehaptic run: {why}the slave left no report; logs in {run_dir}")
        return 1
    summary = merge_reports(
        cfg, opts, slave_rep, load_report(run_dir / "master.json"), load_report(run_dir / "netem.json")
    )
    summary["transport"] = zproto  # what the roles spoke: tls over the relay's tcp
    summary["run_dir"] = str(run_dir)
    recording = None if args.no_recording else merge_recordings(run_dir)
    if recording is not None:
        summary["recording"] = str(recording)
        if args.rrd:
            try:
                shutil.copyfile(recording, args.rrd)
            except OSError as exc:
                SAY.warning(f"telehaptic run: could not copy the recording to {args.rrd}: {exc.strerror}")
    from telehaptic.summary import summary_table

    unwritten = _write_summary(summary, run_dir, args.json)
    if args.json != "-":
        sys.stdout.write(summary_table(summary))
        sys.stdout.write(saved_in(Path(args.runs_dir), run_dir))
    status = 0
    if unwritten:  # the disk filled during the session: the table above is what is kept
        SAY.error(f"telehaptic run: {unwritten}; the summary is the table above")
        status = 1
    quit_ = slave_rep["reason"] == "quit"  # a person ended it, the robot stopped: a completed session
    if (slave_rep["outcome"] == "aborted" and not quit_) or message:
        SAY.warning(f"telehaptic run: {message or slave_rep['reason']}; the slave's data up to then is in {run_dir}")
        status = 130 if message == "interrupted" else 1
    if viewer is not None and viewer.web_url and message != "interrupted":
        from telehaptic.viewer import serve_until_interrupted

        serve_until_interrupted(viewer)
    elif viewer is not None:
        viewer.stop()
    return status
