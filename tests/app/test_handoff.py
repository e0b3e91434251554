"""The recording's hand-off (telemetry.handoff): a real writer process behind a pipe. A real-time
loop never waits for it and counts what it drops; a simulation waits and loses nothing; a writer
that dies is said once; a Ctrl-C meant for the session does not cut the recording short."""

import os
import pickle
import signal
import subprocess
import sys
import threading
import time

import pytest

from telehaptic.configfile import load_config
from telehaptic.maps_io import load_map
from telehaptic.telemetry import handoff
from telehaptic.telemetry.handoff import PIPE_BYTES, SIM_TIME, WALL_TIME, Sinks, Telemetry
from tests.app.test_telemetry import _rows, read_recording

VALUES = {f"/robot/value_{i}": float(i) for i in range(10)}


def _telemetry(tmp_path, realtime):
    cfg = load_config()
    spec = load_map("map1", cfg.robot.body_radius_m)
    timeline = WALL_TIME if realtime else SIM_TIME
    return Telemetry(Sinks(tmp_path / "s.rrd"), "handoff-test", "slave", cfg, spec, timeline, realtime=realtime)


def _tick_bytes(pose=(1.0, 2.0, 0.5)) -> int:
    """What a tick takes on the pipe, from a batch of 50 pickled as the hand-off does."""
    items = [("tick", 10**9 + k, dict(VALUES), pose) for k in range(50)]
    return len(pickle.dumps(("items", 0, items), protocol=pickle.HIGHEST_PROTOCOL)) // 50


def _tick_in_thread(tel, ticks, first_ns=1_000_000_000, pose=(1.0, 2.0, 0.5)):
    """`ticks` ticks 1 ms apart on a thread of their own (a hand-off that blocked would keep it)."""

    def run():
        for k in range(ticks):
            tel.tick(first_ns + k * 1_000_000, dict(VALUES), pose)  # a dict a tick, as a loop makes them

    thread = threading.Thread(target=run, daemon=True)
    thread.start()
    return thread


def test_a_real_time_loop_never_waits_for_a_writer_that_stopped(tmp_path, monkeypatch):
    monkeypatch.setattr(handoff, "MAX_UNSENT_BYTES", 256 << 10)
    tel = _telemetry(tmp_path, realtime=True)
    os.kill(tel._proc.pid, signal.SIGSTOP)  # the writer takes nothing from now on
    try:
        # twice what the pipe and the loop's buffer hold
        thread = _tick_in_thread(tel, 2 * (PIPE_BYTES + (256 << 10)) // _tick_bytes(None), pose=None)
        thread.join(120)
        assert not thread.is_alive()  # every tick returned, the writer stopped all along
        assert tel.dropped > 0
    finally:
        os.kill(tel._proc.pid, signal.SIGCONT)
    end = tel.close()
    assert not end.recorded and end.dropped == tel.dropped
    assert (tmp_path / "s.rrd").exists()  # what it took is there, the gap counted


def test_a_simulation_waits_for_its_writer_and_loses_nothing(tmp_path):
    tel = _telemetry(tmp_path, realtime=False)
    ticks = 2 * PIPE_BYTES // _tick_bytes()  # twice what the pipe holds
    os.kill(tel._proc.pid, signal.SIGSTOP)
    try:
        thread = _tick_in_thread(tel, ticks)
        thread.join(3)
        assert thread.is_alive()  # it waits for the stopped writer
    finally:
        os.kill(tel._proc.pid, signal.SIGCONT)
    thread.join(120)
    assert not thread.is_alive()
    end = tel.close()
    assert end.recorded and end.dropped == 0 and end.live_dropped == 0
    chunks, _ = read_recording(tmp_path / "s.rrd")
    assert _rows(chunks, "/robot/value_3") == ticks and _rows(chunks, "/map/robot") == ticks


def test_a_writer_that_dies_is_said_once_and_the_loop_goes_on(tmp_path, capsys):
    tel = _telemetry(tmp_path, realtime=True)
    _tick_in_thread(tel, 200).join(30)
    os.kill(tel._proc.pid, signal.SIGKILL)
    tel._proc.wait(10)
    _tick_in_thread(tel, 2000, first_ns=2_000_000_000).join(30)  # hand-offs onto a closed pipe
    end = tel.close()
    assert not end.recorded
    err = capsys.readouterr().err
    assert err.count("telemetry stopped") == 1 and "writer process ended" in err
    assert list(tmp_path.iterdir()) == []  # neither the file nor the temporary it left


def test_a_ctrl_c_to_the_session_s_group_leaves_its_recording_whole(tmp_path):
    """The terminal sends Ctrl-C to the whole group: the session stops and closes its recording;
    the writer, in a group of its own, is not cut short."""
    rrd, out = tmp_path / "s.rrd", tmp_path / "s.json"
    cmd = [sys.executable, "-m", "telehaptic", "sim", "--map", "map1", "--realtime", "--rrd", str(rrd)]
    proc = subprocess.Popen([*cmd, "--json", str(out)], stderr=subprocess.PIPE, text=True, start_new_session=True)
    try:
        deadline = time.monotonic() + 60
        while not any(p.name.endswith(".tmp") for p in tmp_path.iterdir()) and time.monotonic() < deadline:
            time.sleep(0.1)
        time.sleep(2.0)  # a couple of seconds of session
        os.killpg(proc.pid, signal.SIGINT)
        _, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    assert proc.returncode == 130, err
    assert "Traceback" not in err and "telemetry stopped" not in err
    chunks, _ = read_recording(rrd)
    assert _rows(chunks, "/map/robot") >= 20  # the seconds it ran, at 20 Hz
    assert [p.name for p in tmp_path.iterdir() if p.name.endswith(".tmp")] == []


@pytest.mark.parametrize("realtime", [True, False])
def test_the_loop_s_process_never_loads_rerun(realtime):
    code = (
        "import sys, tempfile, pathlib\n"
        "from telehaptic.configfile import load_config\n"
        "from telehaptic.maps_io import load_map\n"
        "from telehaptic.telemetry.handoff import Sinks, Telemetry\n"
        "cfg = load_config(); spec = load_map('map1', cfg.robot.body_radius_m)\n"
        "sinks = Sinks(pathlib.Path(tempfile.mkdtemp()) / 's.rrd')\n"
        f"tel = Telemetry(sinks, 'r', 'slave', cfg, spec, 'wall_time', realtime={realtime})\n"
        "tel.tick(1, {'/x': 1.0}); print(tel.close().recorded, 'rerun' in sys.modules)\n"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert done.stdout.split() == ["True", "False"], done.stderr


@pytest.mark.parametrize("realtime", [True, False])
def test_a_real_time_session_s_writer_runs_only_on_idle_time(tmp_path, realtime):
    """SCHED_IDLE for every thread of a real-time session's writer (Rerun's too); a
    simulation's writer, which the simulation waits for, runs as any process."""
    tel = _telemetry(tmp_path, realtime=realtime)
    want = os.SCHED_IDLE if realtime else os.SCHED_OTHER
    deadline = time.monotonic() + 20
    policies: set[int] = set()
    while time.monotonic() < deadline:  # until Rerun's threads are there (its import starts them)
        tids = [int(t) for t in os.listdir(f"/proc/{tel._proc.pid}/task")]
        policies = {os.sched_getscheduler(t) for t in tids}
        if len(tids) > 3 and policies == {want}:
            break
        time.sleep(0.1)
    _tick_in_thread(tel, 100).join(30)
    assert tel.close().recorded
    assert policies == {want}


def test_a_ctrl_c_while_a_simulation_waits_for_its_writer_tears_nothing(tmp_path):
    """A simulation blocked writing to its (here stopped) writer gets a Ctrl-C: the write in
    progress ends whole before the interrupt is raised, and the recording closes whole."""
    code = f"""
import os, signal, sys, threading, time, pathlib
from telehaptic.configfile import load_config
from telehaptic.maps_io import load_map
from telehaptic.telemetry.handoff import SIM_TIME, Sinks, Telemetry
cfg = load_config(); spec = load_map("map1", cfg.robot.body_radius_m)
tel = Telemetry(Sinks(pathlib.Path({str(tmp_path / "s.rrd")!r})), "r", "sim", cfg, spec, SIM_TIME, realtime=False)
writer = tel._proc.pid
os.kill(writer, signal.SIGSTOP)
def interrupt():
    time.sleep(1.0)
    os.kill(os.getpid(), signal.SIGINT)  # the main thread is blocked in the hand-off's write
    time.sleep(0.3)
    os.kill(writer, signal.SIGCONT)
threading.Thread(target=interrupt, daemon=True).start()
ticks = 0
try:
    for k in range(10**6):
        tel.tick(10**9 + k * 10**6, {{f"/robot/value_{{i}}": float(i) for i in range(10)}})
        ticks += 1
except KeyboardInterrupt:
    pass
end = tel.close()
print(ticks, end.recorded)
"""
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0 and "Traceback" not in done.stderr, done.stderr
    ticks, recorded = done.stdout.split()
    assert recorded == "True" and 0 < int(ticks) < 10**6
    chunks, _ = read_recording(tmp_path / "s.rrd")
    # every tick made before the Ctrl-C, and the one it came in (queued before its hand-off), once
    assert int(ticks) <= _rows(chunks, "/robot/value_3") <= int(ticks) + 1


def test_a_writers_leftover_is_removed_and_a_folder_that_could_not_be_made_is_no_error(tmp_path):
    """The session removes what a writer that ended early left; where the recording's folder
    could not be made (a file in its place, the writer said so), there is nothing to remove,
    and the session must not fail on it (it did, when the writer's word came first)."""
    from telehaptic.telemetry.pipe import discard, temporary_path

    left = temporary_path(tmp_path / "s.rrd", 4242)
    left.write_bytes(b"half")
    discard(left)
    assert not left.exists()
    blocker = tmp_path / "file"
    blocker.write_text("x")
    discard(temporary_path(blocker / "s.rrd", 4242))  # NotADirectoryError, kept inside
    assert blocker.read_text() == "x"
