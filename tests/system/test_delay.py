"""Issue 16 on real processes: sessions at 1 s one way, and a delay step to 1 s and back,
reach the goal with both channels passive when the robot closes the heading loop
(operator.heading "local"). The virtual-time grid is tests/integration/test_delay_robust.py
and BENCHMARKS.md's."""

import json
import subprocess
import sys
import time
from dataclasses import replace
from pathlib import Path

import pytest

from telehaptic.configfile import load_config
from telehaptic.link.start import start_wait_s
from telehaptic.netem.control import control
from tests.waiting import under_way

LOCAL = ["--map", "map2", "--algorithm", "vfh", "--deadband", "relative:0.2", "--no-recording"]
LOCAL += ["--set", "operator.heading=local"]


def _run(tmp_path, name, *args, time_limit_s=100.0):
    return subprocess.Popen(
        [sys.executable, "-m", "telehaptic", "run", *LOCAL, "--time-limit", str(time_limit_s), *args]
        + ["--runs-dir", str(tmp_path / name), "--json", str(tmp_path / f"{name}.json")],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
    )


def _start_wait_s(delay_ms, jitter_ms):
    cfg = load_config()
    return start_wait_s(replace(cfg, link=replace(cfg.link, delay_ms=delay_ms, jitter_ms=jitter_ms)))


def _reached_passively(tmp_path, name, proc):
    _, err = proc.communicate(timeout=300)  # (again on an ended one: returns at once)
    assert proc.returncode == 0, (name, err)
    s = json.loads((tmp_path / f"{name}.json").read_text())
    assert s["reached_goal"] and not s["collided"], (name, s["time_s"], s["collision"])
    assert s["energy"]["forward_min_j"] >= 0.0 and s["energy"]["backward_min_j"] >= 0.0, name
    return s


def test_sessions_at_1_s_one_way_and_through_a_step_to_1_s_reach_the_goal(tmp_path):
    """Three sessions at once (each is light: two 20 Hz loops and the relay):
    - over UDP at 1 s each way with 1 % loss: it reaches the goal, and the round trip each
      side measures from the echoes is the link's 2 s;
    - the same with 30 ms of jitter: the relay reorders datagrams; paired, the roles speak
      QUIC, which delivers the handshakes and declarations, and its dials (6-8 s here) and
      Zenoh's lease are given the time a slow, lossy link takes (telehaptic.link.start):
      48 of 48 reached the goal in bench/udp_start.py, three at once. On a loaded CI machine
      it is not sure to: it reaches the goal or ends exit 1 with a line saying why, never in
      silence.
      Its robot may first move as late as the start wait allows (64 s here): a CI run's
      first command arrived 60.8 s after the slave's start and the 100 s limit cut it 8.2 m
      along, driving. So its time limit is the others' plus the start wait;
    - over TCP at 200 ms, stepped to 1 s 6 s into the run for 8 s, then back through the
      relay's control port. The frames are then 0.8 s later than the link's fastest: the
      watchdogs hold the robot while the step lasts (docs/reliability.md, a slowed link),
      and it drives on once the delay is back."""
    udp = ["--transport", "udp", "--delay-ms", "1000", "--loss", "0.01"]
    procs = {
        "udp": _run(tmp_path, "udp", *udp),
        "jitter": _run(tmp_path, "jitter", *udp, "--jitter-ms", "30", time_limit_s=100.0 + _start_wait_s(1000, 30)),
        "step": _run(tmp_path, "step", "--transport", "tcp", "--delay-ms", "200"),
    }
    deadline = time.monotonic() + 30
    while not list((tmp_path / "step").glob("2*/pids.json")):
        assert time.monotonic() < deadline and procs["step"].poll() is None
        time.sleep(0.1)
    ports = json.loads(next((tmp_path / "step").glob("2*/ports.json")).read_text())
    secret = Path(ports["control_secret_file"]).read_text().strip()
    under_way(next((tmp_path / "step").glob("2*/ports.json")).parent, 4.0)
    assert control(ports["control"], {"set": "both", "delay_ms": 1000}, secret=secret) == {"ok": True}
    time.sleep(8.0)  # the fault: the delay stepped to 1 s for 8 s
    assert control(ports["control"], {"set": "both", "delay_ms": 200}, secret=secret) == {"ok": True}
    jitter = procs.pop("jitter")
    _, err = jitter.communicate(timeout=300)
    if jitter.returncode == 0:
        _reached_passively(tmp_path, "jitter", jitter)
    else:
        logs = err + "".join(f.read_text() for f in (tmp_path / "jitter").glob("2*/*.log"))
        assert any(w in logs for w in ("cannot start", "appeared within", "lost")), logs
    for name, proc in procs.items():
        s = _reached_passively(tmp_path, name, proc)
        if name == "udp":
            for direction in ("m2s", "s2m"):
                assert s["clock"][direction]["rtt_s"] == pytest.approx(2.0, abs=0.25), s["clock"]
