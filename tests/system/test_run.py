"""Distributed sessions: slave, netem relay and master as real processes over Zenoh on loopback."""

import dataclasses
import json
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

from tests.waiting import process_state, under_way, wait_until

pytestmark = pytest.mark.system


def _run(tmp_path, *args, timeout=150, env=None):
    env = env or {k: v for k, v in os.environ.items() if k != "RUST_LOG"}
    return subprocess.run(
        [sys.executable, "-m", "telehaptic", "run", "--runs-dir", str(tmp_path), *args],
        capture_output=True,
        text=True,
        timeout=timeout,
        env=env,
    )


def _summary(tmp_path):
    (run_dir,) = [p for p in tmp_path.iterdir() if p.is_dir() and not p.is_symlink()]
    return run_dir, json.loads((run_dir / "summary.json").read_text())


def test_make_run_s_session_over_tcp_reaches_the_goal(tmp_path):
    """What `make run` does: map1, PRF, 200 ms, relative deadband 0.2, the default profile."""
    r = _run(tmp_path, "--map", "map1", "--delay-ms", "200", "--deadband", "relative:0.2")
    assert r.returncode == 0, r.stderr
    run_dir, s = _summary(tmp_path)
    assert s["reached_goal"] and not s["collided"] and s["transport"] == "tcp"
    assert s["energy"]["forward_min_j"] >= 0.0 and s["energy"]["backward_min_j"] >= 0.0
    assert s["streams"]["s2m_wave"]["reduction_pct"] > 80.0
    # every message crossed the relay: it carried at least the bytes the roles published
    w = s["wire"]
    assert (
        w["m2s_bytes"] >= sum(s["streams"][k]["message_bps"] for k in ("m2s_wave", "m2s_cmd")) / 8 * s["time_s"] * 0.9
    )
    assert w["s2m_bytes"] > 0
    # the master's leg as a capture counts it: every frame is a segment at least, and each
    # carries its 66 (or 54) header bytes beside what the relay carried
    assert w["leg_counted"] == "tcp_info segments"
    for d in ("m2s", "s2m"):
        assert w[f"{d}_leg_packets"] >= s["frames"][d]["frames"]
        assert w[f"{d}_leg_l2_bytes"] >= w[f"{d}_bytes"] + 54 * w[f"{d}_leg_packets"]
    for role in ("slave", "master"):  # both loops ran at 20 Hz (figures: BENCHMARKS.md)
        lp = s["loops"][role]
        assert abs(lp["period_ms"]["p50"] - 50.0) < 2.0 and lp["ticks"] > 20 * 20
    assert "reached the goal" in r.stdout and "saved in" in r.stdout
    # runs/latest is the newest run, a relative link (the folder may move with its runs)
    assert (tmp_path / "latest").is_symlink() and os.readlink(tmp_path / "latest") == run_dir.name
    assert f"(also {tmp_path / 'latest'})" in r.stdout
    assert s["profile"] == "default" and len(s["config_hash"]) == 8
    # and it is the session `sim` predicts, within a real link's jitter (tests/system/test_sim_run.py)
    from tests.system.test_sim_run import TOLERANCE, sim_of

    sim = sim_of("map1", "prf")
    assert sim["config_hash"] == s["config_hash"] and abs(s["time_s"] / sim["time_s"] - 1.0) <= TOLERANCE
    assert "to the goal" not in r.stderr and "\x1b" not in r.stderr  # no progress line off a terminal
    for name in ("slave.json", "master.json", "netem.json", "summary.json", "session.rrd"):
        assert (run_dir / name).exists()
    # the roles' parts are merged into session.rrd and not kept beside it (issue 17 finding 6)
    assert not (run_dir / "slave.rrd").exists() and not (run_dir / "master.rrd").exists()
    from tests.app.test_contract_keys import documented_keys, summary_keys

    got, want = summary_keys(s), documented_keys("run")  # docs/contract.md "Every key", exactly
    assert got == want, f"undocumented: {sorted(got - want)}; documented but absent: {sorted(want - got)}"
    assert "zenoh" not in (run_dir / "slave.log").read_text()  # Zenoh's own log only when asked
    from tests.app.test_telemetry import check_recording

    chunks = check_recording(run_dir / "session.rrd", s, "prf", distributed=True)
    from tests.app.test_telemetry import _column, _flat

    rtt = _flat(_column(chunks, "/link/rtt_s", "Scalars:scalars"))  # what the operator's side measures
    # never shorter than the link's 0.4 s; within a tick of it (both sides take frames at their
    # ticks) once the clock filter's 8 samples are all past the start: the feedback is compressed,
    # so 8 samples span seconds, and under load the first ones measured 0.5-0.65 s
    settled = rtt[len(rtt) // 2 :]
    assert len(rtt) > 0.9 * lp["ticks"] and min(rtt) >= 0.39, min(rtt)
    assert all(x <= 0.5 for x in settled), max(settled)


def test_udp_with_one_percent_loss(tmp_path):
    r = _run(
        tmp_path,
        "--map",
        "map1",
        "--delay-ms",
        "200",
        "--deadband",
        "relative:0.2",
        "--transport",
        "udp",
        "--loss",
        "0.01",
        "--profile",
        "dense",
        env={**os.environ, "RUST_LOG": "zenoh_transport=debug"},
    )
    assert r.returncode == 0, r.stderr
    run_dir, s = _summary(tmp_path)
    assert not s["collided"] and s["transport"] == "udp" and s["profile"] == "dense"
    # the roles ran the profile `run` was given, and their reports say so: `report` joins them
    # into the same session's summary, and refuses a profile the reports did not run
    reports = [str(tmp_path / "latest" / f"{r}.json") for r in ("slave", "master", "netem")]
    joined = subprocess.run(
        [sys.executable, "-m", "telehaptic", "report", *reports, "--json", "-"], capture_output=True, text=True
    )
    again = json.loads(joined.stdout)
    assert (again["profile"], again["config_hash"], again["time_s"]) == (s["profile"], s["config_hash"], s["time_s"])
    wrong = subprocess.run(
        [sys.executable, "-m", "telehaptic", "report", reports[0], "--profile", "default"],
        capture_output=True,
        text=True,
    )
    assert wrong.returncode == 2 and "--profile default, but the reports' session ran dense" in wrong.stderr
    for role in ("slave", "master"):  # RUST_LOG: Zenoh's own log, in each role's log
        log = (run_dir / f"{role}.log").read_text()
        assert "New transport opened" in log and "\x1b[" not in log  # a file: no colour codes
    assert s["energy"]["forward_min_j"] >= 0.0 and s["energy"]["backward_min_j"] >= 0.0


def test_killing_the_master_stops_the_robot_and_ends_with_status_1(tmp_path):
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "telehaptic",
            "run",
            "--runs-dir",
            str(tmp_path),
            "--map",
            "map1",
            "--delay-ms",
            "200",
            "--set",
            # short, to see the wait end; not 2 s: the start waits as long for the peer, and
            # two roles starting beside the suite's sessions took longer than 2 s to meet
            "transport.peer_timeout_s=5",
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    deadline = time.monotonic() + 30
    pids = None
    while time.monotonic() < deadline:
        found = [p for p in tmp_path.glob("*/pids.json") if not p.parent.is_symlink()]
        if found:
            pids = json.loads(found[0].read_text())
            break
        time.sleep(0.1)
    assert pids is not None
    under_way(found[0].parent, 3.0, v_mps=0.3)  # path_length_m > 0.5 below
    killed_at = time.time_ns()
    os.kill(pids["master"], signal.SIGKILL)
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 1
    assert "master" in err and "slave's data" in err
    run_dir = found[0].parent
    slave = json.loads((run_dir / "slave.json").read_text())
    assert slave["outcome"] == "aborted" and slave["reason"] == "master lost"
    t0 = slave["t0_ns"]
    # the robot stops within the bound, and stays stopped to the end: the relay closes the
    # slave's side once the 200 ms it holds have left (commands the master sent before it
    # died), the slave sees the liveliness go at once, and stops at its next tick
    # (a stop may begin up to the watchdog's latch before the kill: the suite's load stalled the
    # master 31 ms before it, and the robot, stopped for the late command, never moved again)
    ((start_s, end_s),) = [iv for iv in slave["stops"]["intervals_s"] if t0 + iv[1] * 1e9 > killed_at]
    assert killed_at - 0.5e9 < t0 + start_s * 1e9 <= killed_at + 0.35e9 and end_s == pytest.approx(slave["time_s"])
    assert slave["path_length_m"] > 0.5  # it had been moving
    # ... and the slave waits transport.peer_timeout_s, stopped, for a master to come back
    waited_s = (t0 + slave["time_s"] * 1e9 - killed_at) / 1e9
    assert 5.0 <= waited_s < 6.5
    for pid in pids.values():  # no orphans
        with pytest.raises(ProcessLookupError):
            os.kill(pid, 0)


def _sigint_ignored() -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # as a shell without job control starts `cmd &`


@pytest.mark.parametrize("inherited", ["default", "ignored"])
def test_ctrl_c_stops_all_three_and_keeps_the_data(tmp_path, inherited):
    """Also when `run` was started with SIGINT ignored (a background job of a script): before,
    `kill -INT` was ignored and the session ran on to its goal, exit 0."""
    proc = subprocess.Popen(
        [sys.executable, "-m", "telehaptic", "run", "--runs-dir", str(tmp_path), "--map", "map1"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        preexec_fn=_sigint_ignored if inherited == "ignored" else None,
    )
    deadline = time.monotonic() + 30
    while time.monotonic() < deadline and not [p for p in tmp_path.glob("*/pids.json") if not p.parent.is_symlink()]:
        time.sleep(0.1)
    (pids_file,) = [p for p in tmp_path.glob("*/pids.json") if not p.parent.is_symlink()]
    pids = json.loads(pids_file.read_text())
    under_way(pids_file.parent, 3.0)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130 and "interrupted" in err
    slave = json.loads((pids_file.parent / "slave.json").read_text())
    assert slave["outcome"] == "aborted" and slave["loop"]["ticks"] > 10  # its data up to then
    assert (pids_file.parent / "summary.json").exists()
    for pid in pids.values():
        with pytest.raises(ProcessLookupError):
            os.kill(pid, 0)


def test_run_on_a_terminal_shows_its_progress_once_a_second(tmp_path):
    """Issue 17 finding 2: `make run` was silent for the whole session. On a terminal one
    line is redrawn once a second (time, state, distance to the goal, round trip, wire
    bytes per second) and erased before the summary."""
    import pty

    leader, follower = pty.openpty()
    env = {k: v for k, v in os.environ.items() if k not in ("RUST_LOG", "TERM")}
    cmd = [sys.executable, "-m", "telehaptic", "run", "--runs-dir", str(tmp_path), "--map", "map1"]
    proc = subprocess.Popen([*cmd, "--time-limit", "5"], stdout=subprocess.PIPE, stderr=follower, env=env)
    os.close(follower)
    shown = b""
    try:
        while True:
            try:
                chunk = os.read(leader, 4096)
            except OSError:  # the terminal closed: every writer has ended
                break
            if not chunk:
                break
            shown += chunk
    finally:
        out, _ = proc.communicate(timeout=60)
        os.close(leader)
    assert proc.returncode == 0
    lines = [x for x in shown.decode().split("\r\x1b[K") if "m to the goal" in x]
    assert len(lines) >= 3, shown  # a line a second over the 5 s session (and the meeting first)
    last = lines[-1].split()
    assert last[0] == "t" and float(last[1]) >= 3 and "round trip" in lines[-1] and "wire m2s" in lines[-1]
    assert shown.endswith(b"\r\x1b[K")  # erased: the summary (stdout) starts on a clean line
    assert b"timed out after 5.00 s" in out
    (run_dir,) = [p for p in tmp_path.iterdir() if p.is_dir() and not p.is_symlink()]
    assert not (run_dir / "progress.json").exists()


def test_a_master_that_ends_before_the_slave_has_written_its_data_is_no_early_end(tmp_path):
    """The slave announces its goal until the master has gone, writes its report, then closes
    its link and recording; the master, hearing the end, exits first. Held here for sure: the
    slave is stopped (SIGSTOP) once its report is there, and the master must still end by
    itself (an end queued but not yet sent when the slave stalled once left it waiting out
    its 30 s peer timeout). Before, `run` called that "the master process ended early", exit 1."""
    short_map = str(Path(__file__).with_name("short_map.toml"))
    proc = subprocess.Popen(
        [sys.executable, "-m", "telehaptic", "run", "--runs-dir", str(tmp_path), "--map", short_map],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    pids_file = wait_until(lambda: next(tmp_path.glob("2*/pids.json"), None), 60.0, "the roles started")
    pids = json.loads(pids_file.read_text())
    wait_until(lambda: (pids_file.parent / "slave.json").exists(), 120.0, "the slave's report", every_s=0.005)
    os.kill(pids["slave"], signal.SIGSTOP)
    try:
        wait_until(lambda: process_state(pids["slave"]) in ("T", "Z"), 5.0, "the slave held")
        assert process_state(pids["slave"]) == "T"  # stopped before it had ended
        wait_until(lambda: process_state(pids["master"]) == "Z", 30.0, "the master ends")
    finally:
        os.kill(pids["slave"], signal.SIGCONT)
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 0 and "ended early" not in err, err
    summary = json.loads((pids_file.parent / "summary.json").read_text())
    assert summary["reached_goal"]


def test_a_port_taken_between_its_pick_and_the_bind_starts_the_session_again(tmp_path, monkeypatch, capsys):
    """`run` picks free ports, then its roles bind them; under load another process took one
    in between (the slave: "Address already in use", exit 2, and `run` ended "the slave left
    no report", exit 1). The session now starts again on other ports and runs to its goal."""
    from telehaptic.cli.main import main
    from telehaptic.run import supervisor

    holder = socket.socket()
    holder.bind(("127.0.0.1", 0))
    holder.listen()
    taken = holder.getsockname()[1]
    first = dataclasses.replace(supervisor.Ports.pick(socket.SOCK_STREAM), slave=taken)
    picks = iter([first])
    real_pick = supervisor.Ports.pick
    monkeypatch.setattr(supervisor.Ports, "pick", lambda kind: next(picks, None) or real_pick(kind))
    short_map = str(Path(__file__).with_name("short_map.toml"))
    try:
        code = main(["run", "--runs-dir", str(tmp_path), "--map", short_map, "--no-recording", "--json", "-"])
    finally:
        holder.close()
    out, err = capsys.readouterr()
    assert code == 0, err
    assert "another process took the slave's port; starting again on other ports" in err
    assert json.loads(out)["reached_goal"]
    run_dir, _ = _summary(tmp_path)
    ports = json.loads((run_dir / "ports.json").read_text())
    assert taken not in (ports["slave"], ports["relay"])  # the second start's ports


@pytest.mark.parametrize("role", ["slave", "netem"])
def test_a_role_whose_port_is_taken_says_so_as_run_reads_it(tmp_path, role):
    """What `run` starts again on: the role exits 2 with EADDRINUSE in its log (the slave's
    Zenoh listener or the relay's socket), read by supervisor.lost_its_port."""
    from telehaptic.run.supervisor import lost_its_port

    with socket.socket() as holder:
        holder.bind(("127.0.0.1", 0))
        holder.listen()
        ep = f"tcp/127.0.0.1:{holder.getsockname()[1]}"
        args = ["--listen", ep] + (["--forward", "tcp/127.0.0.1:9"] if role == "netem" else ["--time-limit", "5"])
        r = subprocess.run(
            [sys.executable, "-m", "telehaptic", role, *args], capture_output=True, text=True, timeout=60
        )
    (tmp_path / f"{role}.log").write_text(r.stderr)
    assert r.returncode == 2 and lost_its_port(role, r.returncode, tmp_path), r.stderr
    assert not lost_its_port("master", 2, tmp_path) and not lost_its_port(role, 1, tmp_path)
