"""Telemetry: recordings of simulated and distributed sessions, read back with
Rerun's own reader; live streaming to a viewer's gRPC port and the web viewer;
failures that must not stop a session."""

import json
import math
import os
import signal
import socket
import subprocess
import sys
import time

import numpy as np
import pytest
from rerun.chunk import RrdReader

from telehaptic.telemetry.layout import stadium
from telehaptic.telemetry.sinks import RateBins
from telehaptic.telemetry.viewer import rerun_executable

RERUN = rerun_executable()  # the binary: a signal to the bin/rerun wrapper would leave its child behind
STREAMS = ("m2s_wave", "m2s_cmd", "s2m_wave", "s2m_guide")
VALUES_PER_MESSAGE = {"s2m_guide": 7}  # the summary counts values; a guide message carries 7
COMMON = (
    "/map/walls",
    "/map/goal",
    "/map/start",
    "/map/robot",
    "/map/robot/heading",
    "/map/trail",
    "/map/sonar/rays",
    "/map/sonar/hits",
    "/map/guidance",
    "/force/F_s",
    "/force/F_m",
    "/wave/u_m",
    "/wave/u_s",
    "/wave/v_s",
    "/wave/v_m",
    "/robot/v_cmd",
    "/robot/v",
    "/robot/omega_cmd",
    "/robot/omega",
    "/energy/forward_j",
    "/energy/backward_j",
    "/automaton",
)
PRF = ("/map/prf/critical", "/map/prf/outline")
VFH = ("/map/vfh/cells", "/map/vfh/direction", "/vfh/polar", "/vfh/binary", "/vfh/masked")


def read_recording(path):
    """entity -> list of record batches (non-static and static alike), and the recording ids."""
    reader = RrdReader(str(path))
    chunks: dict[str, list] = {}
    for ch in reader.stream().to_chunks():
        chunks.setdefault(ch.entity_path, []).append(ch.to_record_batch())
    return chunks, {r.recording_id for r in reader.recordings()}


def _rows(chunks, entity):
    return sum(b.num_rows for b in chunks.get(entity, []))


def _column(chunks, entity, name):
    out = []
    for b in chunks.get(entity, []):
        if name in b.schema.names:
            out += b.column(name).to_pylist()
    return out


def _flat(values):
    return [v[0] if isinstance(v, list) else v for v in values]


def check_recording(path, summary, algorithm="prf", distributed=False):
    chunks, ids = read_recording(path)
    assert len(ids) == 1, ids  # one recording, both roles in it
    expected = COMMON + (PRF if algorithm == "prf" else VFH)
    if distributed:
        expected += ("/loop/slave_period_ms", "/loop/master_period_ms")
    missing = [e for e in expected if e not in chunks]
    assert not missing, missing
    for stream in STREAMS:
        # one point per packet: the sent events logged are the coder's sent counts,
        # and each point's value is that packet's size
        events = _flat(_column(chunks, f"/events/{stream}_sent", "Scalars:scalars"))
        st = summary["streams"][stream]
        assert len(events) * VALUES_PER_MESSAGE.get(stream, 1) == st["sent"], stream
        t = summary["time_s"] if distributed is False or stream.startswith("s2m") else None
        if t is not None:
            assert sum(events) == pytest.approx(st["message_bps"] / 8 * t, abs=2), stream
        for kind in ("packets_per_s", "bytes_per_s"):
            assert f"/rates/{stream}/{kind}" in chunks, (stream, kind)
    texts = _flat(_column(chunks, "/automaton", "TextLog:text"))
    # state changes as text: the first state, then changes only (on map 1 the walls are within
    # d_obs all the way, so a run there may stay "at obstacle" to its goal)
    assert texts and set(texts) <= {"no obstacle", "at obstacle", "unsafe", "close to goal", "at goal"}
    assert all(a != b for a, b in zip(texts, texts[1:], strict=False))
    rays = _column(chunks, "/map/sonar/rays", "LineStrips2D:strips")
    assert rays and all(len(r) == 16 for r in rays)  # 16 sonars per perception
    return chunks


def _sim(tmp_path, *args, name="s"):
    out = tmp_path / f"{name}.json"
    r = subprocess.run(
        [sys.executable, "-m", "telehaptic", "sim", *args, "--json", str(out)],
        capture_output=True,
        text=True,
        timeout=120,
    )
    return r, (json.loads(out.read_text()) if out.exists() else None)


def test_sim_recording_prf(tmp_path):
    rrd = tmp_path / "s.rrd"
    r, summary = _sim(tmp_path, "--map", "map2", "--delay-ms", "200", "--deadband", "relative:0.2", "--rrd", str(rrd))
    assert r.returncode == 0, r.stderr
    chunks = check_recording(rrd, summary, "prf")
    assert _rows(chunks, "/map/robot") == round(summary["time_s"] * 20)  # a pose per tick
    assert "/map/obstacles" in chunks and "at obstacle" in _flat(_column(chunks, "/automaton", "TextLog:text"))
    # the felt force is the generated one delayed: their series are logged tick by tick
    f_s = np.array(_flat(_column(chunks, "/force/F_s", "Scalars:scalars")))
    assert len(f_s) == _rows(chunks, "/map/robot") and f_s.max() > 0.1
    # the commanded speed never exceeds the robot's cap
    assert max(_flat(_column(chunks, "/robot/v", "Scalars:scalars"))) <= 0.5 + 1e-6
    # the channel energy the recording shows is the one the summary reports (eq. 3-18)
    e_f = _flat(_column(chunks, "/energy/forward_j", "Scalars:scalars"))
    assert min(0.0, min(e_f)) == pytest.approx(summary["energy"]["forward_min_j"], abs=1e-9)
    assert not list(tmp_path.glob(".*.tmp"))
    # generated and felt force are drawn in colours far apart (issue 17 finding 6)
    (c_s,) = _flat(_column(chunks, "/force/F_s", "SeriesLines:colors"))
    (c_m,) = _flat(_column(chunks, "/force/F_m", "SeriesLines:colors"))
    rgb = [np.array([(c >> 24) & 255, (c >> 16) & 255, (c >> 8) & 255]) for c in (c_s, c_m)]
    assert np.abs(rgb[0] - rgb[1]).sum() > 200


def _timed_positions(chunks, entity):
    """sim_time (s) -> (x, y) of every row of a Points2D entity."""
    out = {}
    for b in chunks.get(entity, []):
        if "Points2D:positions" in b.schema.names:
            times = b.column("sim_time").cast("int64").to_pylist()
            for t, pos in zip(times, b.column("Points2D:positions").to_pylist(), strict=True):
                out[round(t / 1e9, 3)] = tuple(pos[0])
    return out


def _views(tmp_path, heading):
    rrd = tmp_path / f"{heading}.rrd"
    args = ("--map", "map2", "--delay-ms", "500", "--set", f"operator.heading={heading}", "--rrd", str(rrd))
    r, summary = _sim(tmp_path, *args)
    assert r.returncode == 0, r.stderr
    chunks, _ = read_recording(rrd)
    robot, view = _timed_positions(chunks, "/map/robot"), _timed_positions(chunks, "/map/operator_view")
    assert len(view) > 0.8 * len(robot) and _rows(chunks, "/map/operator_view/heading") == len(view)
    return robot, view


def test_the_operator_s_view_lags_the_robot_by_the_delay_or_predicts_it(tmp_path):
    """Issue 16: beside the robot, where the operator believes it is. With the robot steering
    itself ("local"), the guidance's pose: a one-way delay (and a tick) old. With the heading
    "predicted", that pose carried on by the commands sent since: near where the robot is
    when this tick's command takes effect, a one-way delay (less a tick) on."""
    robot, view = _views(tmp_path, "local")
    lags = []
    for t, (x, y) in view.items():
        if t > 5.0:  # under way: the view is where the robot was 0.55 s (11 ticks) before
            then, now = robot[round(t - 0.55, 3)], robot[t]
            lags.append((abs(x - then[0]) + abs(y - then[1]), abs(x - now[0]) + abs(y - now[1])))
    assert max(a for a, _ in lags) < 1e-6 and sum(b for _, b in lags) / len(lags) > 0.1
    robot, view = _views(tmp_path, "predicted")
    ahead, reported = [], []
    for t, (x, y) in view.items():
        later = robot.get(round(t + 0.45, 3))
        if t > 5.0 and later is not None:
            then = robot[round(t - 0.55, 3)]
            ahead.append(abs(x - later[0]) + abs(y - later[1]))
            reported.append(abs(then[0] - later[0]) + abs(then[1] - later[1]))
    assert len(ahead) > 100 and sum(ahead) < 0.25 * sum(reported)


def test_sim_recording_vfh_histograms(tmp_path):
    rrd = tmp_path / "v.rrd"
    r, summary = _sim(tmp_path, "--map", "map2", "--algorithm", "vfh", "--delay-ms", "200", "--rrd", str(rrd))
    assert r.returncode == 0, r.stderr
    chunks = check_recording(rrd, summary, "vfh")
    polar = _column(chunks, "/vfh/polar", "BarChart:values")
    assert len(polar) == _rows(chunks, "/map/sonar/rays")  # one histogram per perception step
    binary = _column(chunks, "/vfh/binary", "BarChart:values")
    sizes = {len(np.asarray(b["buffer"]).ravel()) if isinstance(b, dict) else None for b in binary}
    assert sizes <= {72, None}
    assert _rows(chunks, "/map/vfh/cells") == len(polar)


def test_stadium_is_the_prf_region_boundary():
    """Every outline point lies r from the segment of length l along the heading (eq. 2-9)."""
    x, y, phi, length, r = 1.0, 2.0, math.radians(30), 0.8, 0.3
    pts = stadium(x, y, phi, length, r)
    a = np.array([x, y])
    b = a + length * np.array([math.cos(phi), math.sin(phi)])
    t = np.clip(((pts - a) @ (b - a)) / (length * length), 0.0, 1.0)
    dist = np.linalg.norm(pts - (a + t[:, None] * (b - a)), axis=1)
    assert np.allclose(dist, r) and np.allclose(pts[0], pts[-1])


def test_rate_bins_count_packets_and_bytes_per_second():
    bins, out = RateBins(), []
    for k in range(10):  # 10 packets of 30 B in the first second
        bins.add(k * 100_000_000, 30, out)
    bins.add(2_500_000_000, 50, out)  # a quiet second, then one packet
    assert out == [(1_000_000_000, 10.0, 300.0), (2_000_000_000, 0.0, 0.0)]
    bins.advance(3_000_000_000, out)
    assert out[-1] == (3_000_000_000, 1.0, 50.0)


def test_a_telemetry_failure_is_reported_once_and_the_session_goes_on(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("x")
    r, summary = _sim(tmp_path, "--map", "map1", "--rrd", str(blocker / "s.rrd"))
    assert r.returncode == 0 and summary is not None and summary["reached_goal"]
    assert r.stderr.count("telemetry stopped") == 1 and "Traceback" not in r.stderr


def test_disk_full_mid_session_leaves_no_half_recording(tmp_path):
    small = tmp_path / "small"
    small.mkdir()
    if (
        subprocess.run(["mount", "-t", "tmpfs", "-o", "size=64k", "tmpfs", str(small)], capture_output=True).returncode
        != 0
    ):
        pytest.skip("cannot mount a small tmpfs here (needs root)")
    try:
        r, summary = _sim(tmp_path, "--map", "map2", "--algorithm", "vfh", "--rrd", str(small / "s.rrd"))
        assert r.returncode == 0, r.stderr
        assert summary is not None and summary["reached_goal"]
        assert r.stderr.count("telemetry stopped") == 1 and "No space" in r.stderr
        assert list(small.iterdir()) == []  # neither the file nor its temporary
    finally:
        subprocess.run(["umount", str(small)])


def _free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _wait_port(port, proc, timeout=20):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline and proc.poll() is None:
        with socket.socket() as s:
            if s.connect_ex(("127.0.0.1", port)) == 0:
                return
        time.sleep(0.05)
    raise AssertionError(f"nothing listens on {port}")


def _wait_rows(path, entity, rows, timeout_s=20.0):
    """Until the saved recording holds `rows` rows of `entity` (or the deadline)."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        try:
            chunks = {}
            for ch in RrdReader(str(path)).stream().to_chunks():
                chunks.setdefault(ch.entity_path, []).append(ch.to_record_batch())
            if entity in chunks and _rows(chunks, entity) >= rows:
                return
        except (OSError, RuntimeError, ValueError):  # not there yet, or ends mid-chunk: read it again
            pass
        time.sleep(0.2)


def test_live_stream_to_a_viewer_address(tmp_path):
    """--viewer HOST:PORT streams to a running viewer's gRPC port (here a headless
    `rerun --serve-grpc` that saves what it receives)."""
    port = _free_port()
    sink = subprocess.Popen(
        [RERUN, "--serve-grpc", "--bind", "127.0.0.1", "--port", str(port), "--save", str(tmp_path / "received.rrd")],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    try:
        _wait_port(port, sink)
        r, summary = _sim(tmp_path, "--map", "map1", "--delay-ms", "200", "--viewer", f"127.0.0.1:{port}")
        assert r.returncode == 0, r.stderr
        _wait_rows(tmp_path / "received.rrd", "/map/robot", round(summary["time_s"] * 20))
    finally:
        # the sink saves as it receives; a Ctrl-C it does not heed within seconds is its
        # own (it sometimes lingers on a closed client): what it saved is what is checked
        sink.send_signal(signal.SIGINT)
        try:
            sink.wait(10)
        except subprocess.TimeoutExpired:
            sink.kill()
            sink.wait(10)
    chunks = {}
    for ch in RrdReader(str(tmp_path / "received.rrd")).stream().to_chunks():
        chunks.setdefault(ch.entity_path, []).append(ch.to_record_batch())
    assert "/map/walls" in chunks and "/map/sonar/rays" in chunks
    assert _rows(chunks, "/map/robot") == round(summary["time_s"] * 20)
    assert _rows(chunks, "/events/s2m_wave_sent") == summary["streams"]["s2m_wave"]["sent"]


def test_viewer_address_with_nothing_listening_is_a_notice(tmp_path):
    r, summary = _sim(tmp_path, "--map", "map1", "--viewer", f"127.0.0.1:{_free_port()}")
    assert r.returncode == 0 and summary["reached_goal"]
    assert "no Rerun viewer at" in r.stderr and r.stderr.count("\n") == 1


def test_web_viewer_serves_the_session_until_ctrl_c(tmp_path):
    web = _free_port()
    env = dict(os.environ, XDG_CACHE_HOME=str(tmp_path / "cache"))
    proc = subprocess.Popen(
        [sys.executable, "-m", "telehaptic", "sim", "--map", "map1", "--web", "--web-port", str(web)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=env,
    )
    try:
        # the URL is said before the session starts (to watch it live), and again after it
        first = proc.stderr.readline()
        assert "web viewer: http://127.0.0.1:" in first and "live" in first, first
        line = ""
        deadline = time.monotonic() + 60
        while "Ctrl-C to stop" not in line and time.monotonic() < deadline:
            line = proc.stderr.readline()
        assert line.split()[2] == first.split()[2], (first, line)
        import urllib.request

        with urllib.request.urlopen(f"http://127.0.0.1:{web}/", timeout=10) as resp:
            assert resp.status == 200 and b"rerun" in resp.read().lower()
        # the viewer we started has analytics off, in a config dir of its own
        cfg = json.loads((tmp_path / "cache" / "telehaptic" / "rerun-config" / "rerun" / "analytics.json").read_text())
        assert cfg["analytics_enabled"] is False
    finally:
        proc.send_signal(signal.SIGINT)
        out, _ = proc.communicate(timeout=20)
    assert proc.returncode == 0 and "reached the goal" in out
    with socket.socket() as s:  # the web viewer went with it
        assert s.connect_ex(("127.0.0.1", web)) != 0


def test_view_without_display_says_what_to_do(tmp_path):
    rrd = tmp_path / "s.rrd"
    _sim(tmp_path, "--map", "map1", "--rrd", str(rrd))
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    r = subprocess.run([sys.executable, "-m", "telehaptic", "view", str(rrd)], capture_output=True, text=True, env=env)
    assert r.returncode == 2 and "no display" in r.stderr and "--web" in r.stderr
    r = subprocess.run(
        [sys.executable, "-m", "telehaptic", "view", str(tmp_path / "nope.rrd")],
        capture_output=True,
        text=True,
        env=env,
    )
    assert r.returncode == 2 and "no such recording" in r.stderr


def test_view_web_ends_with_sigterm_and_takes_its_viewer_along(tmp_path):
    """A service manager's (or `kill`'s) SIGTERM ends `view --web` like Ctrl-C: no orphaned
    viewer keeps holding the ports (issue 17 finding 6). The gRPC port is the one asked for."""
    rrd = tmp_path / "s.rrd"
    _sim(tmp_path, "--map", "map1", "--rrd", str(rrd))
    web, grpc = _free_port(), _free_port()
    env = dict(os.environ, XDG_CACHE_HOME=str(tmp_path / "cache"))
    cmd = [sys.executable, "-m", "telehaptic", "view", str(rrd), "--web", "--web-port", str(web)]
    proc = subprocess.Popen(
        [*cmd, "--web-grpc-port", str(grpc)], stderr=subprocess.PIPE, stdout=subprocess.DEVNULL, text=True, env=env
    )
    try:
        line = proc.stderr.readline()
        assert f"127.0.0.1%3A{grpc}%2Fproxy" in line, line
    finally:
        proc.send_signal(signal.SIGTERM)
        proc.communicate(timeout=20)
    assert proc.returncode == 0
    for port in (web, grpc):
        with socket.socket() as s:
            assert s.connect_ex(("127.0.0.1", port)) != 0, port
