"""The Rerun viewers a session streams to: a native viewer we spawn, one the
user already runs (a gRPC address), or the web viewer served from here.

Every viewer we start runs with its own Rerun config directory in which
anonymous usage analytics are disabled (`rerun analytics disable`): no
machine here reaches the internet, and a user should not have to opt out.
The user's own Rerun config is not touched.
"""

from __future__ import annotations

import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from urllib.parse import quote

from telehaptic.chatter import SAY
from telehaptic.common.errors import ConfigError
from telehaptic.lifecycle import end_with_this_process

START_TIMEOUT_S = 15.0


def rerun_executable() -> str:
    """The `rerun` binary shipped with rerun-sdk. Not the `bin/rerun` wrapper script:
    it runs the binary as a child, which a signal to the wrapper would leave behind."""
    try:
        import rerun_cli  # the viewer's binary: sought only when a viewer is asked for

        binary = Path(rerun_cli.__file__).with_name("rerun")
        if binary.is_file():
            return str(binary)
    except ImportError:
        pass
    beside = Path(sys.executable).with_name("rerun")
    found = str(beside) if beside.exists() else shutil.which("rerun")
    if not found:
        raise ConfigError("the Rerun viewer ('rerun', from rerun-sdk) is not installed")
    return found


def private_config_home() -> Path:
    base = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache")
    return base / "telehaptic" / "rerun-config"


def viewer_env() -> dict[str, str]:
    """The environment for a `rerun` we start: analytics off, in a config dir of our own."""
    home = private_config_home()
    cfg_file = home / "rerun" / "analytics.json"
    env = dict(os.environ, XDG_CONFIG_HOME=str(home))
    if not _analytics_disabled(cfg_file):
        home.mkdir(parents=True, exist_ok=True)
        subprocess.run([rerun_executable(), "analytics", "disable"], env=env, capture_output=True, timeout=30)
        if not _analytics_disabled(cfg_file):
            raise ConfigError(f"could not disable Rerun analytics in {cfg_file}")
    return env


def _analytics_disabled(path: Path) -> bool:
    try:
        return json.loads(path.read_text()).get("analytics_enabled") is False
    except (OSError, ValueError, AttributeError):
        return False


def grpc_url(host: str, port: int) -> str:
    return f"rerun+http://{host}:{port}/proxy"


def parse_viewer_address(text: str) -> str:
    """`rerun+http://HOST:PORT/proxy`, `HOST:PORT` or `PORT` -> a gRPC URL."""
    if text.startswith(("rerun://", "rerun+http://", "rerun+https://")):
        return text
    host, _, port = text.rpartition(":")
    if not port.isdigit() or not 0 < int(port) < 65536:
        raise ConfigError(f"--viewer {text}: expected HOST:PORT, PORT or rerun+http://HOST:PORT/proxy")
    return grpc_url(host or "127.0.0.1", int(port))


def url_host_port(url: str) -> tuple[str, int]:
    rest = url.split("://", 1)[1].split("/", 1)[0]
    host, _, port = rest.rpartition(":")
    return host.strip("[]"), int(port)


def listening(host: str, port: int, timeout_s: float = 0.5) -> bool:
    try:
        with socket.create_connection((host, port), timeout=timeout_s):
            return True
    except OSError:
        return False


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@dataclass
class Viewer:
    """A started (or found) viewer: where to send, where to look."""

    grpc_url: str
    web_url: str | None = None
    process: subprocess.Popen | None = None

    def stop(self) -> None:
        """End the viewer we started, and anything it started (its own process group)."""
        if self.process is not None and self.process.poll() is None:
            try:
                os.killpg(self.process.pid, signal.SIGTERM)
                self.process.wait(5)
            except subprocess.TimeoutExpired:
                os.killpg(self.process.pid, signal.SIGKILL)
                self.process.wait()
            except ProcessLookupError:
                pass


def _wait_listening(proc: subprocess.Popen, ports: list[int], what: str, host: str = "127.0.0.1") -> None:
    deadline = time.monotonic() + START_TIMEOUT_S
    while not all(listening(host, p, 0.2) for p in ports):
        if proc.poll() is not None or time.monotonic() > deadline:
            if proc.poll() is None:
                proc.kill()
            raise ConfigError(f"{what} did not start (exit {proc.poll()})")
        time.sleep(0.05)


def spawn_native(port: int | None = None) -> Viewer:
    """A native viewer window, left open after the session (it needs a display)."""
    if not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
        raise ConfigError(
            "--viewer: no display (DISPLAY/WAYLAND_DISPLAY unset); use --web, "
            "or --viewer HOST:PORT of a viewer running elsewhere"
        )
    port = port or _free_port()
    proc = subprocess.Popen(
        [rerun_executable(), "--bind", "127.0.0.1", "--port", str(port), "--expect-data-soon"],
        env=viewer_env(),
        stdin=subprocess.DEVNULL,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,
        preexec_fn=end_with_this_process,  # a killed session takes its viewer with it
    )
    _wait_listening(proc, [port], "the Rerun viewer")
    return Viewer(grpc_url("127.0.0.1", port))


def serve_web(
    web_port: int, grpc_port: int = 0, bind: str = "127.0.0.1", recordings: tuple[str, ...] | list[str] = ()
) -> Viewer:
    """The web viewer over HTTP plus the gRPC proxy the sessions send to; it keeps
    what it received for browsers that connect later (up to its memory limit).
    `bind` is where both listen (0.0.0.0 for a browser on another machine);
    `grpc_port` 0 takes a free one."""
    grpc_port = grpc_port or _free_port()
    proc = subprocess.Popen(
        [
            rerun_executable(),
            "--serve-web",
            "--bind",
            bind,
            "--port",
            str(grpc_port),
            "--web-viewer-port",
            str(web_port),
            "--server-memory-limit",
            "2GiB",
            *recordings,
        ],
        env=viewer_env(),
        stdin=subprocess.DEVNULL,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,
        preexec_fn=end_with_this_process,  # a killed session takes its viewer with it
    )
    local = "127.0.0.1" if bind in ("0.0.0.0", "127.0.0.1") else bind
    _wait_listening(proc, [grpc_port, web_port], "the Rerun web viewer", local)
    # the browser loads the page and then dials the gRPC proxy itself: both URLs carry the
    # name a browser elsewhere reaches this machine by when the viewer listens beyond loopback
    seen_as = socket.gethostname() if bind in ("0.0.0.0", "::") else bind
    browser_grpc = grpc_url(seen_as, grpc_port)
    web_url = f"http://{seen_as}:{web_port}/?url={quote(browser_grpc, safe='')}"
    return Viewer(grpc_url(local, grpc_port), web_url, proc)


@dataclass(frozen=True)
class ViewerOptions:
    """Where a session is watched live: `--viewer [ADDR]` (spawn one, or a running viewer's
    address), or `--web` with its ports and bind address."""

    address: str | None = None
    web: bool = False
    web_port: int = 9090
    web_bind: str = "127.0.0.1"
    web_grpc_port: int = 0

    @property
    def asked(self) -> bool:
        return self.address is not None or self.web


def open_viewer(options: ViewerOptions) -> Viewer | None:
    """What `--viewer [ADDR]` and `--web` ask for; None for neither (no window is opened).
    The web viewer's URL is said at once, so that the session can be watched live."""
    viewer_arg, web, web_port = options.address, options.web, options.web_port
    web_bind, web_grpc_port = options.web_bind, options.web_grpc_port
    if viewer_arg is not None and web:
        raise ConfigError("--viewer and --web: choose one")
    if web:
        for port, option in ((web_port, "--web-port"), (web_grpc_port, "--web-grpc-port")):
            if port and listening("127.0.0.1" if web_bind in ("0.0.0.0", "::") else web_bind, port, 0.2):
                raise ConfigError(f"{option} {port}: already in use")
        viewer = serve_web(web_port, web_grpc_port, web_bind)
        SAY.info(f"web viewer: {viewer.web_url}  (open it now: the session streams to it live)")
        return viewer
    if viewer_arg is None:
        return None
    if viewer_arg == "spawn":
        return spawn_native()
    url = check_reachable(parse_viewer_address(viewer_arg), "")
    return Viewer(url) if url else None


def check_reachable(url: str, who: str) -> str | None:
    """The URL if something listens there; else a one-line notice and None (the
    session goes on recording to its file only)."""
    host, port = url_host_port(url)
    if listening(host, port):
        return url
    SAY.warning(
        f"telehaptic{' ' + who if who else ''}: no Rerun viewer at {url}; "
        "telemetry goes to the recording file only (if any)"
    )
    return None


def serve_until_interrupted(viewer) -> None:
    """Keep the web viewer up for the user to look at the session; Ctrl-C (or SIGTERM,
    from a service manager or `kill`) ends it and the viewer with it, so that no orphaned
    viewer keeps holding the port."""

    def _stop(signum: int, frame: object) -> None:
        raise KeyboardInterrupt

    previous = signal.signal(signal.SIGTERM, _stop)
    # Ctrl-C explicitly: started with SIGINT ignored (a script's background job), Python leaves it so
    previous_int = signal.signal(signal.SIGINT, _stop)
    try:  # the line inside: a SIGTERM right after it is still caught here
        SAY.info(f"web viewer: {viewer.web_url}  (Ctrl-C to stop)")
        while viewer.process.poll() is None:
            time.sleep(0.5)
    except KeyboardInterrupt:
        pass
    finally:
        viewer.stop()
        signal.signal(signal.SIGTERM, previous)
        signal.signal(signal.SIGINT, previous_int)
