"""Slave and master in two network namespaces joined by a veth pair: the bytes the
relay counted agree with the interface counters of the veth.

The relay runs beside the master (namespace B) and forwards to the slave
(namespace A) across the veth, so everything on the veth is relay <-> slave
TCP: each frame carries 14 (Ethernet) + 20 (IPv4) + 32 (TCP with timestamps)
= 66 bytes of headers, SYNs a few more, ARP frames none of TCP's.
"""

import json
import os
import secrets
import selectors
import shutil
import subprocess
import sys
import time

import pytest

pytestmark = pytest.mark.system

HEADER_BYTES = 66


def _sh(*cmd, check=True):
    return subprocess.run(list(cmd), capture_output=True, text=True, check=check)


def _can_make_namespaces() -> str | None:
    if os.geteuid() != 0:
        return "needs root to make network namespaces"
    if shutil.which("ip") is None:
        return "needs iproute2's ip"
    probe = f"thp{secrets.token_hex(3)}"
    r = _sh("ip", "netns", "add", probe, check=False)
    if r.returncode != 0:
        return f"ip netns add failed: {r.stderr.strip()}"
    _sh("ip", "netns", "del", probe, check=False)
    return None


@pytest.fixture
def two_hosts():
    reason = _can_make_namespaces()
    if reason:
        pytest.skip(reason)
    tag = secrets.token_hex(3)
    a, b, va, vb = f"ths{tag}", f"thm{tag}", f"vs{tag}", f"vm{tag}"
    try:
        _sh("ip", "netns", "add", a)
        _sh("ip", "netns", "add", b)
        _sh("ip", "link", "add", va, "type", "veth", "peer", "name", vb)
        _sh("ip", "link", "set", va, "netns", a)
        _sh("ip", "link", "set", vb, "netns", b)
        for ns, dev, addr in ((a, va, "10.213.0.1/30"), (b, vb, "10.213.0.2/30")):
            _sh("ip", "netns", "exec", ns, "sysctl", "-q", f"net.ipv6.conf.{dev}.disable_ipv6=1", check=False)
            _sh("ip", "-n", ns, "addr", "add", addr, "dev", dev)
            _sh("ip", "-n", ns, "link", "set", dev, "up")
            _sh("ip", "-n", ns, "link", "set", "lo", "up")
        yield a, b, vb
    finally:
        _sh("ip", "netns", "del", a, check=False)
        _sh("ip", "netns", "del", b, check=False)


def _counters(ns, dev):
    out = {}
    for name in ("tx_bytes", "rx_bytes", "tx_packets", "rx_packets"):
        out[name] = int(_sh("ip", "netns", "exec", ns, "cat", f"/sys/class/net/{dev}/statistics/{name}").stdout)
    return out


def test_relay_bytes_agree_with_veth_counters(two_hosts, tmp_path):
    ns_slave, ns_master, dev = two_hosts
    exe = [sys.executable, "-m", "telehaptic"]
    pair = tmp_path / "netns.pair"  # two hosts pair as docs/hosts.md says: one file, both roles
    subprocess.run([*exe, "pair", str(pair)], check=True, capture_output=True)
    common = [
        "--pair",
        str(pair),
        "--map",
        "map1",
        "--delay-ms",
        "100",
        "--deadband",
        "relative:0.2",
        "--time-limit",
        "8",
        "--session",
        "netns",
    ]
    before = _counters(ns_master, dev)
    procs = []
    try:
        procs.append(
            subprocess.Popen(
                [
                    "ip",
                    "netns",
                    "exec",
                    ns_slave,
                    *exe,
                    "slave",
                    *common,
                    "--listen",
                    "tcp/10.213.0.1:7447",
                    "--report",
                    str(tmp_path / "slave.json"),
                ],
                stdout=subprocess.DEVNULL,
                stderr=open(tmp_path / "slave.log", "w"),
            )
        )
        procs.append(
            subprocess.Popen(
                [
                    "ip",
                    "netns",
                    "exec",
                    ns_master,
                    *exe,
                    "netem",
                    "--listen",
                    "tcp/127.0.0.1:7448",
                    "--forward",
                    "tcp/10.213.0.1:7447",
                    "--delay-ms",
                    "100",
                    "--report",
                    str(tmp_path / "netem.json"),
                ],
                stdout=subprocess.DEVNULL,
                stderr=open(tmp_path / "netem.log", "w"),
            )
        )
        time.sleep(0.5)  # the relay listens in its namespace before the master dials it
        master = subprocess.Popen(
            [
                "ip",
                "netns",
                "exec",
                ns_master,
                *exe,
                "master",
                *common,
                "--connect",
                "tcp/127.0.0.1:7448",
                "--report",
                str(tmp_path / "master.json"),
            ],
            stdout=subprocess.DEVNULL,
            stderr=open(tmp_path / "master.log", "w"),
        )
        procs.append(master)
        assert procs[0].wait(timeout=60) == 0, (tmp_path / "slave.log").read_text()
        assert master.wait(timeout=30) == 0
        procs[1].terminate()
        procs[1].wait(timeout=10)
    finally:
        for p in procs:
            if p.poll() is None:
                p.kill()
    after = _counters(ns_master, dev)
    report = json.loads((tmp_path / "netem.json").read_text())
    relay = report["directions"]
    slave = json.loads((tmp_path / "slave.json").read_text())
    assert slave["time_s"] > 7.0 and slave["tally"]["s2m_wave"][0] > 100  # a session ran across
    d = {k: after[k] - before[k] for k in after}
    # TCP payload on the veth = frame bytes minus the headers of every frame
    sent_payload = d["tx_bytes"] - HEADER_BYTES * d["tx_packets"]
    recv_payload = d["rx_bytes"] - HEADER_BYTES * d["rx_packets"]
    assert relay["m2s"]["bytes_out"] > 2_000 and relay["s2m"]["bytes_in"] > 2_000
    # what may differ: SYN options, ARP frames and TCP options (SACK blocks on a few
    # frames) that the fixed header size does not see: 4, 40 and 160 bytes were seen in
    # ~15 kB, so the bound is 1.5 % (or 100 bytes)
    for payload, relayed, what in (
        (sent_payload, relay["m2s"]["bytes_out"], "m2s"),
        (recv_payload, relay["s2m"]["bytes_in"], "s2m"),
    ):
        assert abs(payload - relayed) < max(100, 0.015 * relayed), (what, d, relay[what])

    # the relay's own count of the slave's leg (the summary's wire.*_leg_* are the master's,
    # counted the same way): the kernel's segments of its socket, as the veth saw them, less
    # the ARP frames and the last FIN/ACKs after the relay read its counters
    leg = report["forward_leg"]
    assert leg["counted"] == "tcp_info segments"
    for packets, l2, way in ((d["tx_packets"], d["tx_bytes"], "m2s"), (d["rx_packets"], d["rx_bytes"], "s2m")):
        assert 0 <= packets - leg[f"{way}_packets"] <= 8, (way, d, leg)
        assert abs(l2 - leg[f"{way}_l2_bytes"]) < max(600, 0.015 * l2), (way, d, leg)


STRANGER = """
import json, sys
from pathlib import Path
from telehaptic.link.pairing import make_pairing
from telehaptic.link.security import secured_endpoint
from tests.system.test_strangers import Stranger
end, session, other = sys.argv[1], sys.argv[2], sys.argv[3]
plain = Stranger([end], session)  # the role's port, spoken plain
paired = Stranger([secured_endpoint(end)], session, make_pairing(Path(other)))  # another pairing's certificates
print("attacking", flush=True)
plain.attack(session, 4.0)
paired.attack(session, 2.0)
heard = [k for s in (plain, paired) for k in s.heard if not k.endswith(("/m2s/end", "/s2m/end"))]
tokens = [k for s in (plain, paired) for k in s.tokens if k.endswith("alive/slave")]
print(json.dumps({"heard": heard, "tokens": tokens}), flush=True)
plain.close()
paired.close()
"""


def _listening(ns, transport, port):
    flag = "-ltnH" if transport == "tcp" else "-lunH"
    return f":{port}" in _sh("ip", "netns", "exec", ns, "ss", flag, check=False).stdout


@pytest.mark.parametrize("transport", ["tcp", "udp"])
def test_a_stranger_on_the_operator_s_host_drives_nothing(two_hosts, tmp_path, transport):
    """Strangers across two hosts: the slave listens on its veth address, paired; a stranger
    beside the master — plain, and with another pairing's certificates — holds the master's
    token, answers the slave's hello with junk and forges quit and goal from before the
    master starts. The slave waits for its own master, the session reaches its goal, and
    the stranger hears none of it."""
    ns_slave, ns_master, _ = two_hosts
    exe = [sys.executable, "-m", "telehaptic"]
    pair = tmp_path / "netns.pair"
    subprocess.run([*exe, "pair", str(pair)], check=True, capture_output=True)
    common = ["--pair", str(pair), "--map", "map1", "--delay-ms", "0", "--session", "netns"]
    common += ["--time-limit", "60"]
    end = f"{transport}/10.213.0.1:7447"
    report = tmp_path / "slave.json"
    procs = []
    try:
        slave = subprocess.Popen(
            ["ip", "netns", "exec", ns_slave, *exe, "slave", *common, "--listen", end, "--report", str(report)],
            stdout=subprocess.DEVNULL,
            stderr=open(tmp_path / "slave.log", "w"),
        )
        procs.append(slave)
        deadline = time.monotonic() + 30
        while not _listening(ns_slave, transport, 7447):
            assert time.monotonic() < deadline and slave.poll() is None, (tmp_path / "slave.log").read_text()
            time.sleep(0.1)
        stranger = subprocess.Popen(
            ["ip", "netns", "exec", ns_master, sys.executable, "-c", STRANGER, end, "netns", str(tmp_path / "x.pair")],
            stdout=subprocess.PIPE,
            stderr=open(tmp_path / "stranger.log", "w"),
            text=True,
        )
        procs.append(stranger)
        ready = selectors.DefaultSelector()
        ready.register(stranger.stdout, selectors.EVENT_READ)
        assert ready.select(timeout=30), (tmp_path / "stranger.log").read_text()
        assert stranger.stdout.readline().strip() == "attacking", (tmp_path / "stranger.log").read_text()
        time.sleep(2.0)  # the stranger alone with the waiting slave, as a first-come takeover is
        assert slave.poll() is None, (tmp_path / "slave.log").read_text()
        master = subprocess.run(
            ["ip", "netns", "exec", ns_master, *exe, "master", *common, "--connect", end],
            capture_output=True,
            text=True,
            timeout=120,
        )
        assert master.returncode == 0, master.stderr
        assert slave.wait(timeout=30) == 0, (tmp_path / "slave.log").read_text()
        assert ready.select(timeout=30), (tmp_path / "stranger.log").read_text()
        said = json.loads(stranger.stdout.readline())
    finally:
        for p in procs:
            if p.poll() is None:
                p.kill()
    outcome = json.loads(report.read_text())["outcome"]
    assert outcome == "reached_goal", outcome
    assert said == {"heard": [], "tokens": []}, said
