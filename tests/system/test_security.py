"""Strangers on the network: Zenoh mutual TLS, user/password authentication and
access control, switched on by the [security] config section, with certificates
this test makes itself (`telehaptic certs`). Real Zenoh sessions on loopback."""

import json
import subprocess
import sys
import time
from dataclasses import replace

import pytest
import zenoh

from telehaptic.configfile import load_config
from telehaptic.link.endpoints import free_port
from telehaptic.link.security import apply_security
from telehaptic.link.zenoh_config import zenoh_config
from tests.waiting import wait_until

# one worker runs them all: they share the module's sessions (made once)
pytestmark = [pytest.mark.system, pytest.mark.xdist_group("security")]


@pytest.fixture(scope="module")
def secure(tmp_path_factory):
    d = tmp_path_factory.mktemp("certs")
    r = subprocess.run([sys.executable, "-m", "telehaptic", "certs", str(d / "a")], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    other = subprocess.run([sys.executable, "-m", "telehaptic", "certs", str(d / "b")], capture_output=True, text=True)
    assert other.returncode == 0
    return load_config([d / "a" / "security.toml"], []).security, load_config([d / "b" / "security.toml"], []).security


def _node(role, sec, listen=(), connect=()):
    c = zenoh_config(list(listen), list(connect))
    if sec is not None:
        apply_security(c, sec, role)
    return zenoh.open(c)


class Listener:
    """A role's node listening on tls/, with a subscriber on every key of the session."""

    def __init__(self, role, sec):
        self.port = free_port(__import__("socket").SOCK_STREAM)
        self.z = _node(role, sec, listen=[f"tls/127.0.0.1:{self.port}"])
        self.got = []
        self.sub = self.z.declare_subscriber(
            "telehaptic/s/**", lambda smp: self.got.append((str(smp.key_expr), smp.payload.to_bytes()))
        )

    def remote(self):
        """What arrived from elsewhere (a node also hears its own puts)."""
        return [(k, p) for k, p in self.got if p.startswith(b"from-")]


def _dial(listener, role, sec, wait_s=2.0):
    z = _node(role, sec, connect=[f"tls/127.0.0.1:{listener.port}"])
    deadline = time.monotonic() + wait_s
    while time.monotonic() < deadline and not z.info.peers_zid():
        time.sleep(0.05)
    return z


def test_without_the_credentials_a_process_cannot_connect(secure):
    sec, foreign = secure
    slave = Listener("slave", sec)
    try:
        attempts = {
            "no TLS at all": None,
            "another CA's certificates": foreign,
            "the master's certificate, a wrong password": replace(sec, users_file=str(foreign.users_file)),
        }
        for what, cred in attempts.items():
            if cred is None:  # a plain tcp/ session cannot even speak to a tls/ port
                z = zenoh.open(zenoh_config([], [f"tcp/127.0.0.1:{slave.port}"]))
                time.sleep(1.5)
            else:
                z = _dial(slave, "master", cred)
            try:
                assert not z.info.peers_zid(), what
                z.put("telehaptic/s/m2s/cmd", b"from-stranger")
                time.sleep(0.3)
            finally:
                z.close()
        assert slave.remote() == []
    finally:
        slave.z.close()


def test_the_masters_credentials_publish_on_m2s_only(secure):
    sec, _ = secure
    slave, master_node = Listener("slave", sec), Listener("master", sec)
    try:
        # to the slave: the master's identity may publish on m2s/*, not on s2m/*
        rogue = _dial(slave, "master", sec)
        assert rogue.info.peers_zid()
        rogue.put("telehaptic/s/m2s/cmd", b"from-master-m2s")
        rogue.put("telehaptic/s/s2m/guide", b"from-master-s2m")
        # to the master: the master's identity is not the slave's, so it may not publish s2m/*
        rogue2 = _dial(master_node, "master", sec)
        assert rogue2.info.peers_zid()
        rogue2.put("telehaptic/s/s2m/wave", b"from-master-s2m")
        time.sleep(1.0)  # a window for what must not arrive
        assert slave.remote() == [("telehaptic/s/m2s/cmd", b"from-master-m2s")]
        assert master_node.remote() == []
        # while the slave's identity may publish s2m/* to the master
        real = _dial(master_node, "slave", sec)
        real.put("telehaptic/s/s2m/wave", b"from-slave-s2m")
        wait_until(master_node.remote, 10.0, "the slave's identity heard")
        assert master_node.remote() == [("telehaptic/s/s2m/wave", b"from-slave-s2m")]
        for z in (rogue, rogue2, real):
            z.close()
    finally:
        slave.z.close()
        master_node.z.close()


def test_a_secured_distributed_session_reaches_the_goal(secure, tmp_path):
    sec, _ = secure
    cfg = tmp_path / "security.toml"
    cfg.write_text(
        "[security]\ntls = true\nauth = true\nacl = true\n"
        + "".join(
            f'{k} = "{getattr(sec, k)}"\n'
            for k in ("ca_cert", "slave_cert", "slave_key", "master_cert", "master_key", "users_file")
        )
    )
    r = subprocess.run(
        [
            sys.executable,
            "-m",
            "telehaptic",
            "run",
            "--config",
            str(cfg),
            "--runs-dir",
            str(tmp_path),
            "--deadband",
            "relative:0.2",
            "--no-recording",
        ],
        capture_output=True,
        text=True,
        timeout=150,
    )
    assert r.returncode == 0, r.stderr
    (run_dir,) = [p for p in tmp_path.iterdir() if p.is_dir() and not p.is_symlink()]
    s = json.loads((run_dir / "summary.json").read_text())
    assert s["reached_goal"] and not s["collided"] and s["wire"]["m2s_bytes"] > 0  # through the relay, in TLS
    assert s["transport"] == "tls" and "wire (tls, through the relay)" in r.stdout  # what the roles spoke


@pytest.mark.parametrize(
    "setting, message",
    [
        ("tls = true\n", "security.ca_cert: needed for security.tls"),
        ("acl = true\n", "security.acl needs security.tls"),
        ('auth = true\nusers_file = "/nonexistent"\n', "no such file"),
    ],
)
def test_an_incomplete_security_section_is_one_line(tmp_path, setting, message):
    cfg = tmp_path / "s.toml"
    cfg.write_text("[security]\n" + setting)
    r = subprocess.run(
        [sys.executable, "-m", "telehaptic", "run", "--config", str(cfg), "--runs-dir", str(tmp_path)],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert r.returncode == 2 and message in r.stderr and r.stderr.count("\n") == 1, r.stderr
