"""Attacks and failures of issue 15 against running roles (real processes on loopback),
each measured from outside: the session's recording, its summary, its exit status."""

import json
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from telehaptic.run.healthcheck import bound
from tests.app.test_telemetry import read_recording
from tests.waiting import children, process_state, under_way, wait_until

pytestmark = pytest.mark.system
# map 2 up to just past its first sphere: for the attacks whose subject is not the route
SHORT_MAP = str(Path(__file__).with_name("short_map.toml"))


def _start_run(tmp_path, *args, preexec_fn=None):
    proc = subprocess.Popen(
        [sys.executable, "-m", "telehaptic", "run", "--runs-dir", str(tmp_path), *args],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        preexec_fn=preexec_fn,
    )
    deadline = time.monotonic() + 30
    while time.monotonic() < deadline:
        found = [p for p in tmp_path.glob("*/pids.json") if not p.parent.is_symlink()]
        if found:
            return proc, found[0].parent, json.loads(found[0].read_text())
        time.sleep(0.1)
    proc.kill()
    raise AssertionError("no pids.json")


def _robot_speed(run_dir):
    """(wall-clock ns, measured speed m/s) of every slave tick in the session's recording."""
    chunks, _ = read_recording(run_dir / "session.rrd")
    rows = []
    for b in chunks["/robot/v"]:
        times = b.column("wall_time").cast("int64").to_pylist()
        rows += [(t, v[0]) for t, v in zip(times, b.column("Scalars:scalars").to_pylist(), strict=True)]
    return sorted(rows)


def test_a_stalled_slave_does_not_move_on_its_backlog(tmp_path):
    """Finding 1: SIGSTOP the slave for 2 s, SIGCONT. Its loop skips the ticks it missed
    instead of replaying them, and the commands that queued up meanwhile are judged by when
    they were sent (their lateness), so the robot does not move on them: before, it drove
    0.70 m on commands up to 1.5 s old. It resumes on fresh commands and reaches the goal."""
    proc, run_dir, pids = _start_run(tmp_path, "--map", SHORT_MAP, "--delay-ms", "200", "--deadband", "relative:0.2")
    under_way(run_dir, 4.0, v_mps=0.3)
    stopped_ns = time.time_ns()
    os.kill(pids["slave"], signal.SIGSTOP)
    time.sleep(2.0)  # the fault: the slave stalled 2 s
    resumed_ns = time.time_ns()
    os.kill(pids["slave"], signal.SIGCONT)
    out, err = proc.communicate(timeout=120)
    assert proc.returncode == 0, err
    summary = json.loads((run_dir / "summary.json").read_text())
    assert summary["reached_goal"] and not summary["collided"]
    loop = summary["loops"]["slave"]
    # the stall is the loop's longest period (2.56 s in a fresh-clone suite on a slow machine:
    # SIGCONT and the next tick come late); a loaded machine adds stalls of its own (3 in all,
    # 3.29 s, beside three compose sessions), so the sum is no measure of this one
    longest_s = loop["period_ms"]["max"] / 1000.0
    assert loop["stalls"] >= 1 and 1.8 <= longest_s <= 2.8 and loop["skipped_ticks"] >= 35, loop
    speed = _robot_speed(run_dir)
    dt = 0.05
    before = sum(abs(v) * dt for t, v in speed if stopped_ns - 1e9 <= t < stopped_ns)
    moved = sum(abs(v) * dt for t, v in speed if stopped_ns <= t <= resumed_ns + 0.3e9)
    assert before > 0.2  # it was moving (0.5 m/s at most) in the second before the stop
    assert moved < 0.05, moved  # and not on the backlog: the stall and the 0.3 s after it
    assert summary["energy"]["forward_min_j"] >= 0.0 and summary["energy"]["backward_min_j"] >= 0.0


def test_a_relay_that_delays_2_5_s_stops_the_robot_within_the_bound(tmp_path):
    """Finding 2: the relay's delay raised from 200 ms to 2.5 s mid-session (its control
    port). Before, every 2.5 s-old command was obeyed (11 m driven to 9 cm of an obstacle);
    now the frames are 2.3 s later than the link's fastest, hence as old: the robot is still
    from tau + watchdog + ramp + a tick = 1.0 s after the change (the bound of an m2s
    outage, docs/reliability.md) until the delay is back, and then drives on."""
    from telehaptic.netem.control import control

    proc, run_dir, _ = _start_run(tmp_path, "--map", SHORT_MAP, "--delay-ms", "200", "--deadband", "relative:0.2")
    ports = json.loads((run_dir / "ports.json").read_text())
    port, secret = ports["control"], Path(ports["control_secret_file"]).read_text().strip()
    under_way(run_dir, 4.0, v_mps=0.3)
    changed_ns = time.time_ns()
    assert control(port, {"set": "both", "delay_ms": 2500}, secret=secret) == {"ok": True}
    time.sleep(6.0)  # the fault: 2.5 s one way for 6 s
    restored_ns = time.time_ns()
    assert control(port, {"set": "both", "delay_ms": 200}, secret=secret) == {"ok": True}
    out, err = proc.communicate(timeout=150)
    assert proc.returncode == 0, err
    summary = json.loads((run_dir / "summary.json").read_text())
    assert summary["reached_goal"] and not summary["collided"]
    speed = _robot_speed(run_dir)
    dt = 0.05
    assert sum(abs(v) * dt for t, v in speed if changed_ns - 1e9 <= t < changed_ns) > 0.2  # it was moving
    moved = sum(abs(v) * dt for t, v in speed if changed_ns + 1.0e9 <= t <= restored_ns)
    assert moved < 0.02, moved
    # the master saw its guidance come late, or too old to take (transport.max_age_s)
    assert summary["late"]["s2m"] + summary["clock"]["s2m"]["old_frames"] > 0
    assert summary["energy"]["forward_min_j"] >= 0.0 and summary["energy"]["backward_min_j"] >= 0.0


def _free_port():
    import socket

    s = socket.socket()
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    return port


def test_the_relay_control_port_refuses_bad_lines_and_lives_on(tmp_path):
    """Finding 11 against a running `telehaptic netem`: '"outage": "false"' turned the outage
    on, a JSON line that was not an object killed the handler, lines had no length limit
    (300 MB: 344 MB RSS), 1e300 ms delays and 1e-300 b/s caps were taken, and any local
    user could set the delay. Each is refused with its reason now, nothing changes, and
    the port answers the holder of its secret after them all."""
    import socket

    from telehaptic.netem.control import control

    ctl, secret_file = _free_port(), tmp_path / "control.secret"
    proc = subprocess.Popen(
        [sys.executable, "-m", "telehaptic", "netem", "--listen", f"tcp/127.0.0.1:{_free_port()}"]
        + ["--forward", f"tcp/127.0.0.1:{_free_port()}", "--control", f"127.0.0.1:{ctl}", "--delay-ms", "200"]
        + ["--control-secret-file", str(secret_file)],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        deadline = time.monotonic() + 20
        while True:
            try:
                secret = secret_file.read_text().strip()
                control(ctl, {"stats": True}, secret=secret)
                break
            except OSError:
                assert time.monotonic() < deadline and proc.poll() is None
                time.sleep(0.1)
        assert secret_file.stat().st_mode & 0o777 == 0o600 and len(secret) >= 40
        for forged in ({}, {"secret": "x" * len(secret)}, {"secret": 1}):  # none, a wrong one, not text
            reply = control(ctl, {"set": "both", "delay_ms": 2500} | forged)
            assert reply["ok"] is False and "secret" in reply["error"], reply
        assert "delay_ms" not in control(ctl, {"stats": True})  # the counters are not shown either
        bad = ['{"outage": "false"}', "[1]", "5", '{"delay_ms": 1e300}', '{"rate_bps": 1e-300}', '{"set": "x"}']
        with socket.create_connection(("127.0.0.1", ctl), timeout=5) as s, s.makefile("rw") as fh:
            for line in bad:  # one connection: the handler survives each
                cmd = json.loads(line) if line.startswith("{") else None
                fh.write((json.dumps(cmd | {"secret": secret}) if cmd else line) + "\n")
                fh.flush()
                assert json.loads(fh.readline())["ok"] is False, line
        with socket.create_connection(("127.0.0.1", ctl), timeout=5) as s:
            try:
                for _ in range(300):  # 30 MB without a newline: cut at 4 kB, the connection closed
                    s.sendall(b"x" * 100_000)
            except OSError:
                pass
        stats = control(ctl, {"stats": True}, secret=secret)
        assert stats["m2s"]["outage"] is False and stats["s2m"]["outage"] is False
        assert stats["m2s"]["delay_ms"] == pytest.approx(200.0) and stats["control_refused"] == 4
        rss_kb = int(next(x for x in open(f"/proc/{proc.pid}/status") if x.startswith("VmRSS")).split()[1])
        assert rss_kb < 200_000, rss_kb
        assert control(ctl, {"set": "m2s", "outage": True}, secret=secret) == {"ok": True}
        assert control(ctl, {"stats": True}, secret=secret)["m2s"]["outage"] is True
    finally:
        proc.terminate()
        proc.wait(timeout=10)


def test_a_masked_liveliness_does_not_hide_a_killed_master(tmp_path):
    """Finding 7: a stranger holding `alive/master` kept a killed master "present", so the
    slave ran to its time limit. The master's own frames count too: unheard for the lease
    (3 s) it is gone, and the slave ends "master lost" peer_timeout_s after that. Insecure:
    a paired session lets no stranger declare anything (test_strangers.py); this is the
    rule the frames keep beneath the link's."""
    import zenoh

    from telehaptic.link.transport import key
    from telehaptic.link.zenoh_config import zenoh_config

    proc, run_dir, pids = _start_run(
        tmp_path, "--map", "map2", "--time-limit", "40", "--set", "transport.peer_timeout_s=5", "--insecure"
    )
    # the stranger comes once the master has: a token there before it makes the slave wait for
    # the stranger's announcement, and a master slower than the start wait (the peer timeout) arrives too late
    under_way(run_dir, 1.0)
    ports = json.loads((run_dir / "ports.json").read_text())
    z = zenoh.open(zenoh_config([], [f"tcp/127.0.0.1:{ports['slave']}"]))
    try:
        token = z.liveliness().declare_token(key(ports["session"], "alive/master"))
        under_way(run_dir, 3.0)  # with the stranger's token beside the master's
        killed = time.monotonic()
        os.kill(pids["master"], signal.SIGKILL)
        out, err = proc.communicate(timeout=60)
        ended = time.monotonic()
        token.undeclare()
    finally:
        z.close()
    assert proc.returncode == 1
    slave = json.loads((run_dir / "slave.json").read_text())
    assert slave["reason"] == "master lost", slave["reason"]
    # the lease, the peer timeout and the run's own ending (reports, the merged recording:
    # 5.2 s on a slow machine), against the ~36 s to the time limit that the masked token held
    assert ended - killed < 3.0 + 5.0 + 10.0


def _alive(pid):
    return process_state(pid) != "Z"


def _gone_within(pids, seconds):
    deadline = time.monotonic() + seconds
    while any(_alive(p) for p in pids) and time.monotonic() < deadline:
        time.sleep(0.1)
    return [p for p in pids if _alive(p)]


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGHUP])
def test_run_ends_its_roles_on_sigterm_and_sighup_and_keeps_their_data(tmp_path, sig):
    """Finding 9: SIGTERM or SIGHUP to `run` left the relay running indefinitely and the
    master for 17 s, with no summary. Now they end as with Ctrl-C: every role stopped, the
    summary written from what they wrote, exit 130."""
    proc, run_dir, pids = _start_run(tmp_path, "--map", "map2", "--no-recording")
    under_way(run_dir, 4.0, v_mps=0.2)
    proc.send_signal(sig)
    out, err = proc.communicate(timeout=30)
    assert proc.returncode == 130, err
    assert _gone_within(list(pids.values()), 5.0) == []
    summary = json.loads((run_dir / "summary.json").read_text())
    assert summary["time_s"] > 3.0 and summary["path_length_m"] > 0.5


def test_a_killed_run_takes_its_roles_with_it(tmp_path):
    """SIGKILL cannot be caught: each role asked the kernel to be told when `run` dies."""
    proc, run_dir, pids = _start_run(tmp_path, "--map", "map2", "--no-recording")
    under_way(run_dir, 2.0)
    proc.kill()
    proc.wait(timeout=10)
    assert _gone_within(list(pids.values()), 10.0) == []


def test_a_killed_experiment_takes_its_workers_with_it(tmp_path):
    exp = tmp_path / "e.toml"
    exp.write_text(
        'name = "e"\n[defaults]\nmaps = ["map2"]\nalgorithms = ["prf", "vfh"]\n'
        '[[sets]]\nname = "s"\nruns = 40\ndelays_ms = [200.0]\ndeadbands = ["none"]\n'
    )
    proc = subprocess.Popen(
        [sys.executable, "-m", "telehaptic", "experiment", str(exp), "--jobs", "2", "--out", str(tmp_path / "o")],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )

    def two_workers():
        found = children(proc.pid)
        return found if len(found) >= 2 else None

    workers = wait_until(two_workers, 30.0, "the experiment's two workers")
    proc.kill()
    proc.wait(timeout=10)
    assert _gone_within(workers, 10.0) == []


def test_3000_udp_sources_leave_the_session_reaching_its_goal(tmp_path):
    """Finding 6: 3 000 UDP source ports within a second at the relay killed its receive
    thread (a socket and a thread per source): the relay stayed up and forwarded nothing."""
    import resource
    import socket

    def common_limit():  # the usual 1 024 descriptors a process, which the flood used up
        resource.setrlimit(resource.RLIMIT_NOFILE, (1024, 1024))

    proc, run_dir, _ = _start_run(
        tmp_path,
        "--map",
        SHORT_MAP,
        "--transport",
        "udp",
        "--deadband",
        "relative:0.2",
        "--no-recording",
        preexec_fn=common_limit,
    )
    relay_port = json.loads((run_dir / "ports.json").read_text())["relay"]
    under_way(run_dir, 2.0)
    socks = []
    for _ in range(3000):
        s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        s.sendto(b"\x00" * 8, ("127.0.0.1", relay_port))
        socks.append(s)
        if len(socks) == 200:
            for x in socks:
                x.close()
            socks = []
    for x in socks:
        x.close()
    out, err = proc.communicate(timeout=150)
    assert proc.returncode == 0, err
    summary = json.loads((run_dir / "summary.json").read_text())
    assert summary["reached_goal"] and not summary["collided"]
    netem = json.loads((run_dir / "netem.json").read_text())
    assert netem["directions"]["m2s"]["packets_in"] > 3000  # the flood did arrive


def test_a_huge_message_does_not_swell_the_slave(tmp_path):
    """Finding 6: Zenoh's 1 GiB default message size let a 900 MB message take the slave to
    2.3 GB. Now 64 kB: a 200 MB put by a stranger is dropped at the slave's link (insecure:
    paired, no stranger's put arrives at all)."""
    import zenoh

    from telehaptic.link.transport import key
    from telehaptic.link.zenoh_config import zenoh_config

    proc, run_dir, pids = _start_run(tmp_path, "--map", SHORT_MAP, "--no-recording", "--insecure")
    ports = json.loads((run_dir / "ports.json").read_text())
    under_way(run_dir, 2.0)

    def rss_mb():
        with open(f"/proc/{pids['slave']}/status") as fh:
            return int(next(x for x in fh if x.startswith("VmRSS")).split()[1]) / 1024

    before = rss_mb()
    z = zenoh.open(zenoh_config([], [f"tcp/127.0.0.1:{ports['slave']}"]))
    try:
        z.put(key(ports["session"], "m2s/frame"), b"\x00" * (200 << 20))
        time.sleep(3.0)  # the fault: the slave given 3 s with the 200 MB message
        after = rss_mb()
    finally:
        z.close()
    out, err = proc.communicate(timeout=120)
    assert proc.returncode == 0, err
    assert after - before < 10.0, (before, after)  # 53 -> 73 MB before the limit, on this machine
    assert json.loads((run_dir / "summary.json").read_text())["reached_goal"]


def test_a_skewed_master_is_measured_and_obeyed(tmp_path):
    """Finding 8: the master's host 10 s behind the slave's (libfaketime on the master's
    process only). Before, the slave refused its frames in silence as "sent before it
    started" (163 frames, 8 s; the goal in 30.6 s); now the frames' echoes measure the
    offset: one line in each log, the offset in the reports, nothing refused."""
    import libfaketime

    port = _free_port()
    base = [sys.executable, "-m", "telehaptic"]
    common = ["--map", "map1", "--time-limit", "60"]
    slave = subprocess.Popen(
        [*base, "slave", "--listen", f"tcp/127.0.0.1:{port}", *common, "--report", str(tmp_path / "slave.json")],
        stderr=subprocess.PIPE,
        text=True,
    )
    _, preload = libfaketime.get_reload_information()
    skewed = {**os.environ, **preload, "FAKETIME": "-10s"}
    wait_until(lambda: bound("tcp", port), 30.0, "the slave listens")  # then the master starts, as a user would
    master = subprocess.Popen(
        [*base, "master", "--connect", f"tcp/127.0.0.1:{port}", *common, "--report", str(tmp_path / "master.json")],
        stderr=subprocess.PIPE,
        text=True,
        env=skewed,
    )
    try:
        _, slave_err = slave.communicate(timeout=90)
        _, master_err = master.communicate(timeout=30)
    finally:
        for p in (slave, master):
            if p.poll() is None:
                p.kill()
    assert slave.returncode == 0 and master.returncode == 0, slave_err + master_err
    rep = json.loads((tmp_path / "slave.json").read_text())
    mrep = json.loads((tmp_path / "master.json").read_text())
    assert rep["outcome"] == "reached_goal" and rep["time_s"] < 26.0  # 22-24 s without a skew
    # within 0.2 s: a loop lagging under the suite's load skews even the least round trip's
    # sample (0.12 s off in a fresh-clone suite on a machine several times slower)
    assert rep["clock"]["offset_s"] == pytest.approx(-10.0, abs=0.2)
    assert mrep["clock"]["offset_s"] == pytest.approx(10.0, abs=0.2)
    assert rep["frames"]["rejected"] == 0 and rep["clock"]["old_frames"] == 0
    # The line gives the first estimate past the tolerance: 9.9x or 10.0x s on an idle machine.
    # A frame is stamped with its tick's time, so a peer's loop that lags under the suite's other
    # sessions skews one sample beyond its round trip (9.88 s, and 9.81 s with a 0.1 s round
    # trip, were seen); the reports' filtered offset (least round trip) above is held closer.
    behind = re.findall(r"the master's clock is (\d+\.\d+) s behind this host's", slave_err)
    ahead = re.findall(r"the slave's clock is (\d+\.\d+) s ahead of this host's", master_err)
    assert len(behind) == 1 and float(behind[0]) == pytest.approx(10.0, abs=0.3), slave_err
    assert len(ahead) == 1 and float(ahead[0]) == pytest.approx(10.0, abs=0.3), master_err


def _loop_p99_ms(summary):
    return summary["loops"]["slave"]["period_ms"]["p99"]


def test_a_garbage_flood_keeps_the_slave_loop_on_time(tmp_path):
    """Finding 6: a flood of garbage on m2s/frame at the slave's endpoint stretched its loop
    to 1 s (a Python callback per message on Zenoh's threads). The frames now wait in a
    Zenoh ring the loop drains: its p99 period stays below the command watchdog's latch.
    What the flood does to the session itself (insecure: a stranger may publish; paired, the
    flooder cannot join): the robot moves on no garbage, and the session either reaches its
    goal or ends saying why."""
    flood = [sys.executable, str(os.path.join(os.path.dirname(__file__), "..", "..", "bench", "flood.py"))]
    args = ("--map", "map2", "--deadband", "relative:0.2", "--no-recording", "--time-limit", "15", "--insecure")
    clean_proc, clean_dir, _ = _start_run(tmp_path / "clean", *args)
    assert clean_proc.wait(timeout=120) == 0
    clean = json.loads((clean_dir / "slave.json").read_text())
    proc, run_dir, _ = _start_run(tmp_path / "flood", *args)
    ports = json.loads((run_dir / "ports.json").read_text())
    flooder = subprocess.Popen(
        [*flood, "--connect", f"tcp/127.0.0.1:{ports['slave']}", "--key", f"telehaptic/{ports['session']}/m2s/frame"],
        stdout=subprocess.PIPE,
        text=True,
    )
    try:
        out, err = proc.communicate(timeout=150)
    finally:
        flooder.terminate()
        put = json.loads(flooder.communicate(timeout=30)[0])
    flooded = json.loads((run_dir / "slave.json").read_text())
    p99 = clean["loop"]["period_ms"]["p99"], flooded["loop"]["period_ms"]["p99"]
    print(f"slave loop p99: {p99[0]:.2f} ms clean, {p99[1]:.2f} ms flooded; {put}; {flooded['reason']}")
    said = f"p99 {p99}, {put}, {flooded['frames']['rejected']} rejected, {flooded['full_drains']} full drains"
    assert put["put"] > 1_000_000 and flooded["frames"]["rejected"] > 100_000 and flooded["full_drains"] > 0, said
    # finding 6 was 20x (1 s). Now the session starts under the flood and runs, so the loop
    # does its work beside draining a full ring each tick, with the flooder on one of the two
    # cores and the suite's sessions beside it: 105-252 ms against 50-78 ms clean were seen.
    # How much slower is a measurement for bench/, not the suite's to time; the rule held here
    # is the robot's: no period as long as the watchdog's latch, past it a stale command drives,
    # unless the machine is so loaded that the clean session's own p99 is a fifth of it
    watchdog_ms = 1000.0 * float(clean["session"]["config"]["transport"]["watchdog_s"])
    assert p99[1] < max(watchdog_ms, 5.0 * p99[0]), said
    assert flooded["collision"] is None  # nothing of the garbage steered it
    assert flooded["outcome"] != "aborted" or flooded["reason"] == "no start", flooded["reason"]
    if flooded["reason"] == "no start":  # drowned: nothing of the master's got through
        assert flooded["path_length_m"] < 0.05 and "cannot start" in (run_dir / "slave.log").read_text()


def test_udp_sessions_with_jitter_start_or_say_why(tmp_path):
    """Finding 12: over UDP with 30 ms of jitter the relay reorders datagrams, Zenoh drops a
    reliable message that arrives after a later one, and a declaration lost at the start
    is never sent again: sessions sat with a direction dead, in silence, to their time
    limit and exited 0 without moving (2 of 8 at 200 ms here). Over plain UDP (`--insecure`:
    paired, QUIC delivers them) the dialling role opens its Zenoh session again when it has
    no accepted frame after a few seconds, and a role that still has none after
    peer_timeout_s ends, exit 1, saying why. Three sessions at once."""
    results = []
    for wave in (range(0, 3),):
        procs = {
            seed: subprocess.Popen(
                [sys.executable, "-m", "telehaptic", "run", "--transport", "udp", "--jitter-ms", "30", "--insecure"]
                + ["--delay-ms", "200", "--seed", str(100 + seed), "--no-recording", "--time-limit", "100"]
                + ["--set", "transport.peer_timeout_s=20"]
                + ["--runs-dir", str(tmp_path / f"s{seed}"), "--json", str(tmp_path / f"s{seed}.json")],
                stdout=subprocess.DEVNULL,
                stderr=subprocess.PIPE,
                text=True,
            )
            for seed in wave
        }
        for seed, p in procs.items():
            _, err = p.communicate(timeout=200)
            logs = err + "".join(f.read_text() for f in (tmp_path / f"s{seed}").glob("2*/*.log"))
            summary = json.loads((tmp_path / f"s{seed}.json").read_text()) if p.returncode == 0 else {}
            results.append((seed, p.returncode, summary.get("reached_goal"), summary.get("reopened"), logs))
    print("\n".join(str(r[:4]) for r in results))
    for seed, rc, goal, _, logs in results:
        if rc == 0:
            assert goal, (seed, logs)  # never again a silent session that did not move
        else:
            assert any(w in logs for w in ("cannot start", "appeared within", "lost")), (seed, rc, logs)
    # the mechanism works at all; how often a start succeeds is bench/udp_start.py's to say (in
    # one CI run under full load 2 of 3 could not start, and said so)
    assert sum(bool(goal) for _, _, goal, _, _ in results) >= 1, results


def test_1000_idle_tcp_connections_do_not_keep_the_master_out(tmp_path):
    """Finding 6: 1 000 idle TCP connections to an unsecured slave kept the master out ("no
    master appeared within 30 s"). Here they are opened before the master starts, under
    the usual 1 024 descriptors: the master gets in (Zenoh gives up a handshake that does
    not come, and dials again by itself) and the session reaches its goal."""
    import resource
    import socket

    def common_limit():
        resource.setrlimit(resource.RLIMIT_NOFILE, (1024, 1024))

    port = _free_port()
    base = [sys.executable, "-m", "telehaptic"]
    common = ["--map", "map1", "--time-limit", "60"]
    slave = subprocess.Popen(
        [*base, "slave", "--listen", f"tcp/127.0.0.1:{port}", *common, "--report", str(tmp_path / "slave.json")],
        preexec_fn=common_limit,
        stderr=subprocess.PIPE,
        text=True,
    )
    socks, procs = [], [slave]
    try:
        deadline = time.monotonic() + 20
        while not socks and time.monotonic() < deadline:  # the slave listens
            try:
                socks.append(socket.create_connection(("127.0.0.1", port), timeout=1))
            except OSError:
                time.sleep(0.1)
        while len(socks) < 1000:
            socks.append(socket.create_connection(("127.0.0.1", port), timeout=2))
        master = subprocess.Popen(
            [*base, "master", "--connect", f"tcp/127.0.0.1:{port}", *common, "--report", str(tmp_path / "master.json")],
            stderr=subprocess.PIPE,
            text=True,
        )
        procs.append(master)
        _, slave_err = slave.communicate(timeout=150)
        master.communicate(timeout=60)
    finally:
        for s in socks:
            s.close()
        for p in procs:
            if p.poll() is None:
                p.kill()
    assert slave.returncode == 0, slave_err
    rep = json.loads((tmp_path / "slave.json").read_text())
    assert rep["outcome"] == "reached_goal" and rep["collision"] is None
