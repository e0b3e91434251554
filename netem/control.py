"""The relay's control port: one JSON command a line (docs/hosts.md, "The relay's control
port") that changes a direction's link while the relay runs, or asks for its counters; on
TCP each command carries the shared secret."""

from __future__ import annotations

import hmac
import json
import os
import socket
import stat
import threading

from .model import GilbertElliott
from .relay import Relay

MAX_CONTROL_LINE = 4096  # bytes: a command is a few dozen
# the documented ranges of a control command's values (docs/contract.md, netem)
CONTROL_RANGES = {
    "delay_ms": (0.0, 60_000.0),
    "jitter_ms": (0.0, 10_000.0),
    "loss": (0.0, 1.0),
    "duplicate": (0.0, 1.0),
    "rate_bps": (0.0, 1e10),
}
MIN_RATE_BPS = 1000.0  # a cap below this (1e-300, say) would hold the link for ever: 0 = none
_SCALE = {"delay_ms": ("delay_s", 1e-3), "jitter_ms": ("jitter_s", 1e-3)}


def _number(cmd: dict, key: str) -> float:
    value = cmd[key]
    lo, hi = CONTROL_RANGES[key]
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not lo <= value <= hi:
        raise ValueError(f"{key} must be a number in [{lo:g}, {hi:g}], not {value!r}")
    if key == "rate_bps" and 0 < value < MIN_RATE_BPS:
        raise ValueError(f"rate_bps must be 0 (no cap) or at least {MIN_RATE_BPS:g}, not {value!r}")
    return float(value)


class Unauthorised(ValueError):
    """A control command without the relay's secret."""


def parse_command(line: str, secret: str | None = None) -> tuple[str, dict[str, object]] | None:
    """A control line -> (direction, changes), or None for {"stats": true}; ValueError,
    with the reason, for anything else: types are checked ("false" is not false), values
    are within CONTROL_RANGES, unknown keys are refused. With a secret, a command must
    carry it as "secret" (Unauthorised otherwise, even for stats: they show the link)."""
    try:
        cmd = json.loads(line)
    except json.JSONDecodeError:
        raise ValueError("not JSON") from None
    if not isinstance(cmd, dict):
        raise ValueError("a command is a JSON object")
    given = cmd.pop("secret", None)
    if secret is not None and not (isinstance(given, str) and hmac.compare_digest(given.encode(), secret.encode())):
        raise Unauthorised('this relay takes commands with its secret only ("secret": the control secret file)')
    if cmd == {"stats": True}:
        return None
    unknown = set(cmd) - {"set", "outage", "burst", *CONTROL_RANGES}
    if unknown:
        raise ValueError(f"unknown key(s) {sorted(unknown)}")
    direction = cmd.get("set", "both")
    if direction not in ("m2s", "s2m", "both"):
        raise ValueError(f"set must be m2s, s2m or both, not {direction!r}")
    if not set(cmd) - {"set"}:  # {} or a direction alone: nothing to change is a mistake, not an ok
        raise ValueError('nothing to change: give delay_ms, jitter_ms, loss, ..., or {"stats": true}')
    changes: dict[str, object] = {}
    for key in CONTROL_RANGES:
        if key in cmd:
            name, scale = _SCALE.get(key, (key, 1.0))
            changes[name] = _number(cmd, key) * scale
    if "outage" in cmd:
        if not isinstance(cmd["outage"], bool):
            raise ValueError(f"outage must be true or false, not {cmd['outage']!r}")
        changes["outage"] = cmd["outage"]
    if "burst" in cmd:  # [P_GB, P_BG] (Gilbert-Elliott), or null for none
        changes["burst"] = _burst(cmd["burst"])
    return direction, changes


def _burst(burst: object) -> GilbertElliott | None:
    if burst is None:
        return None
    if (
        isinstance(burst, list)
        and len(burst) == 2
        and all(not isinstance(p, bool) and isinstance(p, (int, float)) and 0 <= p <= 1 for p in burst)
    ):
        return GilbertElliott(float(burst[0]), float(burst[1]))
    raise ValueError(f"burst must be [P_GB, P_BG] in [0, 1], or null, not {burst!r}")


def serve_control(
    relay: Relay, host: str, port: int, stop: threading.Event, secret: str | None = None
) -> socket.socket:
    """A line-oriented JSON control port on TCP, one command per line:
    {"set": "m2s"|"s2m"|"both", "delay_ms": 1000, "jitter_ms": 5, "loss": 0.1,
     "outage": true, "rate_bps": 64000, "burst": [0.05, 0.3]}  ->  {"ok": true}
    {"stats": true}                      ->  the counters
    Anything else gets {"ok": false, "error": ...} and the connection stays up; a line
    longer than MAX_CONTROL_LINE, or a command without the secret, ends the connection
    (a local user who is not the owner gets nothing).
    """
    srv = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
    srv.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    srv.bind((host, port))
    return _serve(relay, srv, stop, secret)


def serve_control_unix(relay: Relay, path: str, stop: threading.Event) -> socket.socket:
    """The same commands on a Unix socket only its owner may open (mode 0600, made under a
    umask, so there is no moment it is open to others): the file's permission is the
    authentication. A stale socket file (no one answers on it) is replaced; a live one, another
    relay's, and anything that is not a socket are refused."""
    if os.path.lexists(path):
        if not stat.S_ISSOCK(os.lstat(path).st_mode):
            raise FileExistsError(f"{path} exists and is not a socket")
        with socket.socket(socket.AF_UNIX, socket.SOCK_STREAM) as probe:
            if probe.connect_ex(path) == 0:
                raise FileExistsError(f"{path}: another relay serves it (stop that one, or choose another path)")
        os.unlink(path)
    srv = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    old = os.umask(0o177)
    try:
        srv.bind(path)
    finally:
        os.umask(old)
    return _serve(relay, srv, stop, None)


def _serve(relay: Relay, srv: socket.socket, stop: threading.Event, secret: str | None) -> socket.socket:
    srv.listen(4)
    srv.settimeout(0.2)

    def reply_to(line: str) -> tuple[dict, bool]:
        """(the reply, whether the connection ends)"""
        try:
            parsed = parse_command(line, secret)
            if parsed is None:
                return relay.stats(), False
            direction, changes = parsed
            relay.update(direction, **changes)
            return {"ok": True}, False
        except Unauthorised as exc:
            relay.control_refused += 1
            return {"ok": False, "error": str(exc)}, True
        except (ValueError, TypeError) as exc:
            return {"ok": False, "error": str(exc)}, False

    def handle(conn: socket.socket) -> None:
        with conn, conn.makefile("rw", encoding="utf-8", errors="replace") as fh:
            while not stop.is_set():
                try:
                    line = fh.readline(MAX_CONTROL_LINE + 1)
                except OSError:
                    return
                if not line:
                    return
                if len(line) > MAX_CONTROL_LINE and not line.endswith("\n"):
                    reply, last = {"ok": False, "error": f"line longer than {MAX_CONTROL_LINE}"}, True
                else:
                    reply, last = reply_to(line)
                try:
                    fh.write(json.dumps(reply) + "\n")
                    fh.flush()
                except OSError:
                    return
                if last:
                    return

    def loop() -> None:
        while not stop.is_set():
            try:
                conn, _ = srv.accept()
            except TimeoutError:
                continue
            except OSError:
                return
            conn.settimeout(None)
            threading.Thread(target=handle, args=(conn,), daemon=True).start()

    threading.Thread(target=loop, name="relay-control", daemon=True).start()
    return srv


def control(
    where: int | str, command: dict, host: str = "127.0.0.1", timeout_s: float = 2.0, secret: str | None = None
) -> dict:
    """Send one command to a running relay's control port: a TCP port on `host`, or
    "unix:PATH"; `secret` is added to the command when given."""
    if secret is not None:
        command = {**command, "secret": secret}
    if isinstance(where, str) and where.startswith("unix:"):
        sock = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
        sock.settimeout(timeout_s)
        try:
            sock.connect(where[len("unix:") :])
        except OSError:
            sock.close()
            raise
    else:
        sock = socket.create_connection((host, int(where)), timeout=timeout_s)
    with sock, sock.makefile("rw") as fh:
        fh.write(json.dumps(command) + "\n")
        fh.flush()
        return json.loads(fh.readline())
