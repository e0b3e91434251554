"""`telehaptic netem`: the relay as a process of its own, with its control port and report."""

from __future__ import annotations

import contextlib
import json
import math
import os
import secrets
import signal
import stat
import threading
import time
from dataclasses import dataclass
from typing import Any

from telehaptic.chatter import SAY
from telehaptic.common.errors import ConfigError
from telehaptic.files import write_atomically
from telehaptic.link.endpoints import parse_endpoint
from telehaptic.netem.control import serve_control, serve_control_unix
from telehaptic.netem.model import GilbertElliott, LinkParams
from telehaptic.netem.relay import Relay


class IdleWatch:
    """--end-when-idle S: the relay ends by itself once it has carried a session and then
    nothing (no frame, no keep-alive) for S seconds, so that a compose topology ends when
    the roles do. None: it runs until stopped."""

    def __init__(self, after_s: float | None) -> None:
        self.after_s = after_s
        self._count = 0
        self._since_s: float | None = None

    def ended(self, packets: int, now_s: float) -> bool:
        if self.after_s is None:
            return False
        if packets != self._count:
            self._count, self._since_s = packets, now_s
            return False
        return self._since_s is not None and now_s - self._since_s >= self.after_s


def _packets_out(st: dict[str, Any]) -> int:
    return int(st["m2s"]["packets_out"]) + int(st["s2m"]["packets_out"])


@dataclass(frozen=True)
class NetemOptions:
    """`telehaptic netem`'s options (docs/contract.md "CLI"): one endpoint each way, the link
    model of both directions, its seed, the control port, and the report."""

    listen: tuple[str, ...] = ()
    forward: tuple[str, ...] = ()
    delay_ms: float = 0.0
    jitter_ms: float = 0.0
    loss: float = 0.0
    burst: str | None = None
    duplicate: float = 0.0
    rate_bps: float = 0.0
    seed: int = 0
    control: str | None = None
    control_secret_file: str | None = None
    report: str | None = None
    report_every_s: float = 5.0
    end_when_idle_s: float | None = None


def _link_params(o: NetemOptions) -> LinkParams:
    """Both directions' link model, from the options; ConfigError naming the bad one."""
    burst = None
    if o.burst:
        try:
            p_gb, p_bg = (float(x) for x in o.burst.split(","))
            burst = GilbertElliott(p_gb, p_bg)
        except ValueError as exc:
            raise ConfigError(f"--burst {o.burst}: expected P_GB,P_BG in [0, 1] ({exc})") from None
    try:
        return LinkParams(
            delay_s=o.delay_ms / 1000.0,
            jitter_s=o.jitter_ms / 1000.0,
            loss=o.loss,
            burst=burst,
            duplicate=o.duplicate,
            rate_bps=o.rate_bps,
        )
    except ValueError as exc:
        raise ConfigError(str(exc)) from None


def run_netem(o: NetemOptions) -> int:
    """The relay until SIGTERM/SIGINT (or --end-when-idle): its report rewritten every
    report_every_s and written at the end, once what is in flight has left."""
    proto, listen_at, forward_to = _endpoints(o)
    control_at = _control_address(o.control, o.control_secret_file) if o.control else None
    secret = load_or_make_secret(o.control_secret_file) if o.control_secret_file else None
    if not (math.isfinite(o.report_every_s) and o.report_every_s > 0):
        raise ConfigError(f"--report-every-s {o.report_every_s}: must be a number > 0")
    if o.end_when_idle_s is not None and not (math.isfinite(o.end_when_idle_s) and o.end_when_idle_s > 0):
        raise ConfigError(f"--end-when-idle {o.end_when_idle_s}: must be a number of seconds > 0")
    base = _link_params(o)
    try:
        relay = Relay(proto, listen_at, forward_to, {"m2s": base, "s2m": base}, o.seed).start()
    except OSError as exc:  # a busy port, an address not of this host: the user's to change
        raise ConfigError(f"netem: cannot listen on {o.listen[0]} ({exc.strerror or exc})") from None
    stop = threading.Event()
    for sig in (signal.SIGTERM, signal.SIGINT):
        signal.signal(sig, lambda *_: stop.set())
    ctl = None
    if control_at is not None:
        try:
            if isinstance(control_at, str):
                ctl = serve_control_unix(relay, control_at, stop)
            else:
                ctl = serve_control(relay, *control_at, stop, secret=secret)
        except OSError as exc:
            relay.close()
            raise ConfigError(f"--control {o.control}: cannot listen there ({exc.strerror or exc})") from None
    _serve(relay, stop, o, proto)
    time.sleep(max(o.delay_ms / 1000.0, 0.05) + 0.05)  # let what is in flight leave
    _write_netem_report(o.report, relay, proto)
    relay.close()
    if ctl is not None:
        ctl.close()
        if isinstance(control_at, str):
            with contextlib.suppress(OSError):
                os.unlink(control_at)
    return 0


def _endpoints(o: NetemOptions) -> tuple[str, tuple[str, int], tuple[str, int]]:
    """(protocol, where the master connects, the slave's endpoint)."""
    if len(o.listen) != 1 or len(o.forward) != 1:
        raise ConfigError("netem needs exactly one --listen EP and one --forward EP")
    proto, lhost, lport = parse_endpoint(o.listen[0])
    fproto, fhost, fport = parse_endpoint(o.forward[0])
    if proto != fproto:
        raise ConfigError(f"--listen is {proto} but --forward is {fproto}")
    return proto, (lhost, lport), (fhost, fport)


def _serve(relay: Relay, stop: threading.Event, o: NetemOptions, proto: str) -> None:
    """Until stopped, or idle for --end-when-idle: the report and a line every report_every_s."""
    last = time.monotonic()
    idle = IdleWatch(o.end_when_idle_s)
    while not stop.wait(0.5):
        if idle.ended(_packets_out(relay.stats()), time.monotonic()):
            SAY.info(f"netem: nothing to carry for {idle.after_s:g} s since the session's traffic; ending")
            return
        if time.monotonic() - last >= o.report_every_s:
            last = time.monotonic()
            _write_netem_report(o.report, relay, proto)
            st = relay.stats()
            SAY.info(
                f"netem: m2s {st['m2s']['bytes_out']} B / {st['m2s']['packets_out']} pkts, "
                f"s2m {st['s2m']['bytes_out']} B / {st['s2m']['packets_out']} pkts"
            )


def _write_netem_report(path: str | None, relay: Relay, proto: str) -> None:
    """The relay's counters (`run` merges them into the summary's wire lines)."""
    if not path:
        return
    st = relay.stats()
    body = {
        "role": "netem",
        "transport": proto,
        "directions": {d: st[d] for d in ("m2s", "s2m")},
        "connections": st["connections"],
        "leg": st["leg"],
        "forward_leg": st["forward_leg"],
    }
    write_atomically(path, json.dumps(body) + "\n")


UNIX_PATH_MAX = 107  # bytes of sun_path (108 with its NUL), Linux
SECRET_MIN_CHARS = 16


def _control_address(text: str, secret_file: str | None) -> str | tuple[str, int]:
    """--control unix:PATH (the path) or HOST:PORT ((host, port)); a TCP port needs a
    secret: any local user can open it."""
    if text.startswith("unix:"):
        path = text[len("unix:") :]
        if not path or len(os.fsencode(path)) > UNIX_PATH_MAX:
            raise ConfigError(f"--control {text}: a socket path of 1 to {UNIX_PATH_MAX} bytes")
        if secret_file:
            raise ConfigError("--control-secret-file: not with unix:PATH (its file mode guards it)")
        return path
    chost, _, cport = text.rpartition(":")
    if not cport.isdigit() or not 1 <= int(cport) <= 65535:
        raise ConfigError(f"--control {text}: expected unix:PATH or HOST:PORT with a port in 1-65535")
    if not secret_file:
        raise ConfigError(
            f"--control {text}: a TCP control port takes commands from anyone who can reach it; "
            "give --control-secret-file FILE (made if missing) or use --control unix:PATH"
        )
    return chost or "127.0.0.1", int(cport)


def make_secret_file(path: str) -> str:
    """A new random secret (256 bits) in a new file only its owner may read; FileExistsError
    if there is one already (never overwritten: a running relay may use it)."""
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
    secret = secrets.token_urlsafe(32)
    with os.fdopen(fd, "w") as fh:
        fh.write(secret + "\n")
    return secret


def load_or_make_secret(path: str) -> str:
    """The control port's shared secret: read from `path` (a regular file only its owner
    may read, as ssh asks of a key), or, when there is none, a new random one written
    there with mode 0600 and announced."""
    try:
        secret = make_secret_file(path)
    except FileExistsError:
        pass
    except OSError as exc:
        raise ConfigError(f"--control-secret-file {path}: cannot make it ({exc.strerror})") from None
    else:
        SAY.info(f"netem: a new control secret is in {path} (mode 0600)")
        return secret
    try:
        st = os.stat(path)
    except OSError as exc:
        raise ConfigError(f"--control-secret-file {path}: {exc.strerror}") from None
    if not stat.S_ISREG(st.st_mode):
        raise ConfigError(f"--control-secret-file {path}: not a regular file")
    if st.st_uid != os.getuid():
        raise ConfigError(f"--control-secret-file {path}: owned by another user")
    if st.st_mode & 0o077:
        raise ConfigError(
            f"--control-secret-file {path}: others may read it (mode {stat.S_IMODE(st.st_mode):04o}); chmod 600 it"
        )
    try:
        with open(path, encoding="utf-8", errors="replace") as fh:
            secret = fh.read(4096).strip()
    except OSError as exc:
        raise ConfigError(f"--control-secret-file {path}: {exc.strerror}") from None
    if len(secret) < SECRET_MIN_CHARS or any(c.isspace() for c in secret):
        raise ConfigError(f"--control-secret-file {path}: one word of at least {SECRET_MIN_CHARS} characters")
    return secret
