"""No one but the operator drives: by default every session is paired, so a
stranger who reaches a role's port — a Zenoh session of its own, plain or with another
pairing's certificates — joins nothing, hears nothing, and what it sends is acted on by
no one. Each attack is one that took the robot, or ended the session, without a pairing;
measured from outside: the stranger's own view, the run's summary and exit status."""

import json
import selectors
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest
import zenoh

from telehaptic.link.endpoints import free_port
from telehaptic.link.pairing import make_pairing
from telehaptic.link.security import apply_pairing, secured_endpoint
from telehaptic.link.transport import key
from telehaptic.link.zenoh_config import zenoh_config
from tests.waiting import under_way, wait_until

pytestmark = pytest.mark.system
SHORT_MAP = str(Path(__file__).with_name("short_map.toml"))
EXE = [sys.executable, "-m", "telehaptic"]


def _start_run(tmp_path, *args):
    proc = subprocess.Popen(
        [*EXE, "run", "--runs-dir", str(tmp_path), "--map", SHORT_MAP, "--no-recording", *args],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    ports_file = wait_until(lambda: next(tmp_path.glob("2*/ports.json"), None), 30.0, "the run's ports")
    return proc, ports_file.parent, json.loads(ports_file.read_text())


class Stranger:
    """A Zenoh session of someone else's dialling the given endpoints: it watches the
    session's keys and tokens and says what it heard."""

    def __init__(self, endpoints, session, pairing=None):
        c = zenoh_config([], endpoints)
        if pairing is not None:
            apply_pairing(c, pairing, "master")
        self.z = zenoh.open(c)
        self.heard: list[str] = []
        self.tokens: list[str] = []
        self.subs = [
            self.z.declare_subscriber(f"telehaptic/{session}/**", lambda s: self.heard.append(str(s.key_expr))),
            self.z.liveliness().declare_subscriber(
                f"telehaptic/{session}/alive/*", lambda s: self.tokens.append(str(s.key_expr)), history=True
            ),
        ]

    def attack(self, session, seconds):
        """A forged quit to the slave and a forged goal to the master, a master's token, and
        an announcement answered for the master, again and again for `seconds`."""
        token = self.z.liveliness().declare_token(key(session, "alive/master"))
        hello = self.z.declare_queryable(key(session, "m2s/hello"), lambda q: q.reply(q.key_expr, b"{}"))
        deadline = time.monotonic() + seconds
        while time.monotonic() < deadline:
            self.z.put(key(session, "m2s/end"), b"quit")
            self.z.put(key(session, "s2m/end"), b"goal")
            time.sleep(0.1)
        hello.undeclare()
        token.undeclare()

    def close(self):
        self.z.close()


@pytest.mark.parametrize("transport", ["tcp", "udp"])
def test_a_stranger_joins_no_run_and_its_quit_ends_nothing(tmp_path, transport):
    """Without a pairing a plain Zenoh session at the slave's port heard the frames, took
    the epoch, and one forged `quit` ended the run (both roles exit 0, "the operator quit")."""
    proc, run_dir, ports = _start_run(tmp_path, "--transport", transport)
    under_way(run_dir, 1.0)
    ends = [f"{transport}/127.0.0.1:{ports['slave']}", f"{transport}/127.0.0.1:{ports['relay']}"]
    plain = Stranger(ends, ports["session"])  # TLS or QUIC ports: it speaks plain TCP or UDP
    other_pairing = make_pairing(tmp_path / "other.pair")  # the right protocol, another CA
    other = Stranger([secured_endpoint(ep) for ep in ends], ports["session"], other_pairing)
    try:
        plain.attack(ports["session"], 3.0)
        other.attack(ports["session"], 1.0)
        out, err = proc.communicate(timeout=120)
    finally:
        plain.close()
        other.close()
    assert proc.returncode == 0, err
    summary = json.loads((run_dir / "summary.json").read_text())
    assert summary["end_reason"] == "goal" and summary["reached_goal"], summary["end_reason"]
    assert summary["security"] == "paired"
    assert summary["link_protocol"] == ("tls" if transport == "tcp" else "quic")
    for stranger in (plain, other):  # it hears its own puts and token, nothing of the session's
        assert not [k for k in stranger.heard if not k.endswith(("/m2s/end", "/s2m/end"))], stranger.heard[:5]
        assert not [k for k in stranger.tokens if k.endswith("alive/slave")], stranger.tokens


def test_a_slave_alone_on_loopback_waits_for_its_master_through_a_stranger(tmp_path):
    """Without a pairing a stranger holding `alive/master` made a waiting slave ask it for
    its announcement, and a junk answer ended the slave (exit 2) before any master came."""
    slave, port, common = _slave_alone(tmp_path, "alone")
    try:
        stranger = Stranger([f"tcp/127.0.0.1:{port}"], "alone")
        try:
            stranger.attack("alone", 3.0)
        finally:
            stranger.close()
        assert slave.poll() is None  # still waiting, for its own master
        master = subprocess.run(
            [*EXE, "master", *common, "--connect", f"tcp/127.0.0.1:{port}"], capture_output=True, text=True, timeout=120
        )
        assert master.returncode == 0, master.stderr
        assert slave.wait(timeout=30) == 0
    finally:
        if slave.poll() is None:
            slave.kill()
    report = json.loads((tmp_path / "slave.json").read_text())
    assert report["outcome"] == "reached_goal"
    assert "paired: mutual TLS (TLS over TCP) with pairing" in slave.stderr.read()


def _slave_alone(tmp_path, session):
    """A slave listening alone on loopback (the user's own pairing), once it listens: the
    process, its port and the options its master needs too."""
    port = free_port(socket.SOCK_STREAM)
    common = ["--map", SHORT_MAP, "--session", session, "--delay-ms", "0"]
    slave = subprocess.Popen(
        [*EXE, "slave", *common, "--listen", f"tcp/127.0.0.1:{port}", "--report", str(tmp_path / "slave.json")],
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        wait_until(lambda: _accepts(port), 30.0, "the slave listening")
    except AssertionError:
        slave.kill()
        raise
    return slave, port, common


def _accepts(port):
    with socket.socket() as s:
        return s.connect_ex(("127.0.0.1", port)) == 0


@pytest.mark.parametrize(
    "args, said",
    [
        (["slave", "--listen", "tcp/0.0.0.0:7447"], "tcp/0.0.0.0:7447 reaches beyond this machine"),
        (["master", "--connect", "udp/10.0.0.2:7447"], "udp/10.0.0.2:7447 reaches beyond this machine"),
        (["slave", "--listen", "tcp/127.0.0.1:7447", "--insecure", "--pair", "x"], "not allowed with argument"),
        (["slave", "--listen", "tls/127.0.0.1:7447", "--insecure"], "tls/ is always encrypted"),
    ],
)
def test_off_loopback_without_credentials_is_one_line_naming_the_pairing(args, said):
    r = subprocess.run([*EXE, *args], capture_output=True, text=True, timeout=30)
    assert r.returncode == 2 and said in r.stderr and len(r.stderr.strip().splitlines()) == 1, r.stderr
    if "beyond" in said:
        assert "telehaptic pair FILE" in r.stderr and "--insecure" in r.stderr


def test_an_insecure_run_says_so_and_the_summary_records_it(tmp_path):
    proc, run_dir, _ = _start_run(tmp_path, "--insecure")
    out, err = proc.communicate(timeout=120)
    assert proc.returncode == 0, err
    summary = json.loads((run_dir / "summary.json").read_text())
    assert summary["security"] == "insecure" and summary["link_protocol"] == "tcp"
    for role in ("slave", "master"):
        assert "INSECURE: nothing is encrypted" in (run_dir / f"{role}.log").read_text()
    assert not (run_dir / "session.pair").exists()


def test_a_run_s_pairing_is_its_own_and_kept_from_others(tmp_path):
    proc, run_dir, _ = _start_run(tmp_path, "--time-limit", "2")
    proc.communicate(timeout=120)
    pair = run_dir / "session.pair"
    assert pair.stat().st_mode & 0o777 == 0o600
    again, again_dir, _ = _start_run(tmp_path / "again", "--time-limit", "2")
    again.communicate(timeout=120)
    assert (again_dir / "session.pair").read_text() != pair.read_text()


class Churner:
    """`count` idle TCP connections to a port, each opened again as soon as the far end
    drops it: what kept a master out of an unpaired slave (9 474 connections in 33 s)."""

    def __init__(self, port, count):
        self.port, self.count, self.opened = port, count, 0
        self.sel = selectors.DefaultSelector()
        self.stop = threading.Event()
        self.thread = threading.Thread(target=self._run, daemon=True)
        self.thread.start()

    def _open(self):
        try:
            s = socket.create_connection(("127.0.0.1", self.port), timeout=1)
        except OSError:
            return
        s.setblocking(False)
        self.sel.register(s, selectors.EVENT_READ)
        self.opened += 1

    def _run(self):
        while not self.stop.is_set():
            while len(self.sel.get_map()) < self.count and not self.stop.is_set():
                self._open()
            for ready, _ in self.sel.select(timeout=0.1):
                try:
                    gone = ready.fileobj.recv(4096) == b""
                except (ConnectionError, BlockingIOError):
                    gone = True
                if gone:
                    self.sel.unregister(ready.fileobj)
                    ready.fileobj.close()
        for left in list(self.sel.get_map().values()):
            left.fileobj.close()

    def close(self):
        self.stop.set()
        self.thread.join(timeout=10)


def test_churning_connections_do_not_keep_the_master_out(tmp_path):
    """500 idle connections at the slave's port, reopened whenever it drops them, from before
    the master starts: without a pairing both roles ended exit 1 ("no master appeared"),
    no slave report. Paired, the master gets in and the session reaches its goal."""
    slave, port, common = _slave_alone(tmp_path, "churn")
    churner = None
    try:
        churner = Churner(port, 500)
        wait_until(lambda: churner.opened >= 500, 30.0, "500 connections open")
        master = subprocess.run(
            [*EXE, "master", *common, "--connect", f"tcp/127.0.0.1:{port}"], capture_output=True, text=True, timeout=150
        )
        assert master.returncode == 0, master.stderr
        assert slave.wait(timeout=30) == 0
    finally:
        if churner is not None:
            churner.close()
        if slave.poll() is None:
            slave.kill()
    print(f"connections opened: {churner.opened}")
    assert json.loads((tmp_path / "slave.json").read_text())["outcome"] == "reached_goal"
