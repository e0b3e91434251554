"""Killing and restarting a role, on real processes: the other side detects it
(liveliness) and goes safe, and a restarted slave acts on nothing sent before it started."""

import json
import signal
import socket
import subprocess
import sys
import time

import pytest

from tests.waiting import under_way

pytestmark = pytest.mark.system


def _port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _role(name, *args, log):
    return subprocess.Popen([sys.executable, "-m", "telehaptic", name, *args], stdout=log, stderr=subprocess.STDOUT)


def _stop_all(procs, log):
    for p in procs:
        if p.poll() is None:
            p.kill()
            p.wait()
    log.close()


def test_a_restarted_slave_takes_over_and_ignores_what_came_before(tmp_path):
    sp, rp, cp = _port(), _port(), _port()
    common = ["--map", "map1", "--delay-ms", "200", "--deadband", "relative:0.2", "--session", "restart"]
    log = open(tmp_path / "roles.log", "w")
    netem = _role(
        "netem",
        "--listen",
        f"tcp/127.0.0.1:{rp}",
        "--forward",
        f"tcp/127.0.0.1:{sp}",
        "--delay-ms",
        "200",
        "--control",
        f"127.0.0.1:{cp}",
        "--control-secret-file",
        str(tmp_path / "control.secret"),
        log=log,
    )
    slave_args = [*common, "--listen", f"tcp/127.0.0.1:{sp}"]
    progress = ["--progress-file", str(tmp_path / "p1.json")]
    first = _role("slave", *slave_args, "--report", str(tmp_path / "slave1.json"), *progress, log=log)
    master = _role(
        "master", *common, "--connect", f"tcp/127.0.0.1:{rp}", "--report", str(tmp_path / "master.json"), log=log
    )
    procs = [netem, first, master]
    try:
        under_way(tmp_path / "p1.json", 4.0, v_mps=0.2)
        first.send_signal(signal.SIGKILL)
        first.wait()
        time.sleep(1.5)  # the fault: no slave for 1.5 s
        assert master.poll() is None  # the master waits (transport.peer_timeout_s)
        second = _role("slave", *slave_args, "--report", str(tmp_path / "slave2.json"), log=log)
        procs.append(second)
        assert second.wait(timeout=120) == 0
        master.send_signal(signal.SIGTERM)
        assert master.wait(timeout=20) == 0
    finally:
        _stop_all(procs, log)
    s2 = json.loads((tmp_path / "slave2.json").read_text())
    assert s2["outcome"] == "reached_goal" and s2["collision"] is None, (s2["outcome"], s2["reason"])
    # the first command it acted on was sent after it started: nothing older is accepted
    assert s2["first_cmd_sent_ns"] is not None and s2["first_cmd_sent_ns"] >= s2["started_ns"]
    m = json.loads((tmp_path / "master.json").read_text())
    assert m["reason"] in ("stopped", "slave ended (goal)")  # SIGTERM, or the new slave's end came first
    assert not (tmp_path / "slave1.json").exists()  # SIGKILL: no report, nothing half-written


def test_a_restarted_master_is_followed_and_the_robot_waits_for_it(tmp_path):
    sp, rp = _port(), _port()
    common = ["--map", "map1", "--delay-ms", "200", "--deadband", "relative:0.2", "--session", "restart-m"]
    log = open(tmp_path / "roles.log", "w")
    netem = _role(
        "netem", "--listen", f"tcp/127.0.0.1:{rp}", "--forward", f"tcp/127.0.0.1:{sp}", "--delay-ms", "200", log=log
    )
    slave = _role(
        "slave",
        *common,
        "--listen",
        f"tcp/127.0.0.1:{sp}",
        "--report",
        str(tmp_path / "slave.json"),
        "--progress-file",
        str(tmp_path / "progress.json"),
        log=log,
    )
    master_args = [*common, "--connect", f"tcp/127.0.0.1:{rp}"]
    first = _role("master", *master_args, "--report", str(tmp_path / "master1.json"), log=log)
    procs = [netem, slave, first]
    try:
        under_way(tmp_path / "progress.json", 4.0, v_mps=0.2)
        killed_at = time.time_ns()
        first.send_signal(signal.SIGKILL)
        first.wait()
        time.sleep(3.0)  # the fault: no master for 3 s
        assert slave.poll() is None  # waiting, robot stopped
        restarted_at = time.time_ns()
        second = _role("master", *master_args, "--report", str(tmp_path / "master2.json"), log=log)
        procs.append(second)
        assert slave.wait(timeout=120) == 0
        second.send_signal(signal.SIGTERM)
        second.wait(timeout=20)
    finally:
        _stop_all(procs, log)
    s = json.loads((tmp_path / "slave.json").read_text())
    assert s["outcome"] == "reached_goal" and s["collision"] is None
    # stopped from just after the kill until the new master's commands came: the relay
    # closes the slave's side once the 200 ms it holds have left, the slave sees the
    # liveliness go and stops at its next tick (as in test_run.py)
    held = [(s["t0_ns"] + a * 1e9, s["t0_ns"] + b * 1e9) for a, b in s["stops"]["intervals_s"]]
    assert any(a <= killed_at + 0.35e9 and b >= restarted_at for a, b in held), (held, killed_at, restarted_at)
    assert s["stops"]["count"] >= 1 and s["stops"]["longest_s"] >= 3.0
