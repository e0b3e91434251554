"""A person at the wheel, through a real terminal (issue 18): `telehaptic sim --operator
keyboard --realtime` in tmux, driven by `send-keys` at a held key's repeat rate and
read back with `capture-pane`, as a user at a terminal would see it."""

import json
import re
import shutil
import subprocess
import sys
import time

import pytest

pytestmark = pytest.mark.system

REPEAT_S = 0.05  # a held key arrives again and again at about this pace (a terminal's autorepeat)


class Pane:
    """A tmux session running `cmd` in a terminal of `rows` lines, as a person would see it."""

    def __init__(self, name: str, cmd: str, rows: int) -> None:
        self.name = name
        subprocess.run(["tmux", "new-session", "-d", "-s", name, "-x", "110", "-y", str(rows), cmd], check=True)

    def close(self) -> None:
        subprocess.run(["tmux", "kill-session", "-t", self.name], capture_output=True)

    def wait(self, ready, seconds: float) -> None:
        deadline = time.monotonic() + seconds
        while not ready() and time.monotonic() < deadline:
            time.sleep(0.2)

    def keys(self, *keys: str) -> None:
        subprocess.run(["tmux", "send-keys", "-t", self.name, *keys], check=True)

    def text(self) -> str:
        return subprocess.run(["tmux", "capture-pane", "-p", "-t", self.name], capture_output=True, text=True).stdout

    def panel(self) -> tuple[float, float, float] | None:
        """(felt force in N, speed in m/s, distance to the goal in m) as the panel shows them."""
        text = self.text()
        force = re.search(r"felt force F_m \[[#.]+\] ([+-]\d+\.\d+) N", text)
        speed = re.search(r"speed +([+-]\d+\.\d+) m/s", text)
        goal = re.search(r"to the goal +(\d+\.\d+) m", text)
        if force is None or speed is None or goal is None:
            return None
        return float(force.group(1)), float(speed.group(1)), float(goal.group(1))

    def hold(self, key: str, seconds: float, until=None) -> list[tuple[float, float, float]]:
        """Hold `key` for up to `seconds` (until `until(panel)`), reading the panel as it goes."""
        seen, end, next_read = [], time.monotonic() + seconds, 0.0
        while time.monotonic() < end:
            self.keys(key)
            time.sleep(REPEAT_S)
            if time.monotonic() >= next_read:
                next_read = time.monotonic() + 0.25
                now = self.panel()
                if now is not None:
                    seen.append(now)
                    if until is not None and until(now):
                        break
        return seen


@pytest.mark.skipif(shutil.which("tmux") is None, reason="tmux is not installed (apt install tmux)")
def test_a_person_drives_with_the_arrow_keys_feels_the_sphere_lets_go_and_quits(tmp_path):
    out = tmp_path / "person.json"
    name = f"telehaptic-person-{tmp_path.name}"
    keys = tmp_path / "keys.jsonl"
    cmd = (
        f"{sys.executable} -m telehaptic sim --map map2 --operator keyboard --realtime --json {out}"
        f" --record-input {keys}; sleep 30"
    )
    pane = Pane(name, cmd, 32)
    try:
        pane.wait(lambda: pane.panel() is not None, 30)
        assert abs(pane.panel()[1]) < 0.01, pane.text()  # nobody at the keys: the robot stands
        # the up arrow held: the robot moves, and in the open the felt force stays small
        seen = pane.hold("Up", 8.0, until=lambda p: p[1] > 0.3 and p[2] < 10.0)
        assert seen and max(s for _, s, _ in seen) > 0.3, pane.text()
        assert abs(seen[-1][0]) < 0.2, seen
        # every key released: after the dead-man time (0.6 s) the hand lets go, the command says
        # so and the robot stops on its side
        time.sleep(0.6 + 1.0)
        force, speed, _ = pane.panel()
        assert abs(speed) < 0.05, pane.text()

        # held again towards the sphere (map 2: its field begins ~8 m before the goal, 10.7 m
        # from the start): once the robot is under way (starting from rest, the wheel leads
        # the robot for a moment and the wave pushes back: ~0.7 N, briefly), the felt force
        # rises there, not in the open before it
        def pushed_back(p):
            return p[0] > 0.3 and p[1] > 0.3

        seen = pane.hold("Up", 40.0, until=pushed_back)
        near = [(f, g) for f, s, g in seen if pushed_back((f, s, g))]
        assert near and near[0][1] < 8.5, seen
        assert "at obstacle" in pane.text() or "unsafe" in pane.text(), pane.text()
        # q: the robot is stopped first, then the session ends with its summary
        pane.keys("q")
        pane.wait(out.exists, 20)
        pane.wait(lambda: "stream" in pane.text(), 10)  # the summary's table drawn
        text = pane.text()
        assert "ABORTED (quit)" in text and "stream" in text, text
        summary = json.loads(out.read_text())
        assert summary["end_reason"] == "quit" and summary["operator"] == "keyboard"
        assert not summary["collided"] and summary["energy"]["forward_min_j"] >= 0.0
        assert summary["energy"]["backward_min_j"] >= 0.0  # passive with a person as with the autopilot
    finally:
        pane.close()
    # the person's input, replayed on virtual time through the same code, drives the same session
    ticks_s = str(summary["time_s"])  # as long as the person drove: after q the robot is the slave's
    again = subprocess.run(
        [sys.executable, "-m", "telehaptic", "sim", "--map", "map2", "--replay-input", str(keys)]
        + ["--time-limit", ticks_s, "--json", "-"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert again.returncode == 0, again.stderr
    replayed = json.loads(again.stdout)
    assert replayed["operator"] == "replay" and replayed["min_clearance_m"] == summary["min_clearance_m"]
    assert replayed["path_length_m"] == summary["path_length_m"] and replayed["time_s"] == summary["time_s"]


@pytest.mark.skipif(shutil.which("tmux") is None, reason="tmux is not installed (apt install tmux)")
def test_a_person_drives_a_distributed_session_and_quits_it(tmp_path):
    """`telehaptic run --operator keyboard`: the master takes the terminal (its panel), the
    slave and the relay run beside it out of the terminal's Ctrl-C; q lets go, the robot
    stops, the master tells the slave, and the session ends, exit 0, with run's summary."""
    out = tmp_path / "run.json"
    name = f"telehaptic-run-{tmp_path.name}"
    cmd = (
        f"{sys.executable} -m telehaptic run --map map1 --operator keyboard --no-recording"
        f" --runs-dir {tmp_path} --json {out}; echo EXIT $?; sleep 30"
    )
    pane = Pane(name, cmd, 40)
    try:  # the roles meet, then the guidance arrives
        pane.wait(lambda: pane.panel() is not None and "state  —" not in pane.text(), 40)
        assert pane.panel() is not None, pane.text()
        start_m = pane.panel()[2]
        # held until the wheel is fast and the robot, as the guidance reports it, well on its way
        seen = pane.hold("w", 15.0, until=lambda p: p[1] > 0.3 and start_m - p[2] > 0.6)
        assert max(s for _, s, _ in seen) > 0.3, pane.text()  # the wheel's speed, then the robot's
        # let go: after the dead-man time the command says so and the robot stops on its side
        # (protocol 7); the wheel comes to rest against the stopped robot (2.4 s before)
        released, at_rest = time.monotonic(), None
        while at_rest is None and time.monotonic() - released < 6.0:
            time.sleep(0.2)
            if abs(pane.panel()[1]) < 0.05:
                at_rest = time.monotonic() - released
        print(f"wheel at rest {at_rest} s after the last key")
        assert at_rest is not None and at_rest < 0.6 + 2.0, pane.text()
        pane.keys("q")
        pane.wait(lambda: "EXIT" in pane.text(), 30)
        text = pane.text()
        assert "EXIT 0" in text and "ABORTED (quit)" in text, text
        summary = json.loads(out.read_text())
        assert summary["end_reason"] == "quit" and summary["operator"] == "keyboard" and summary["path_length_m"] > 0.5
        assert summary["energy"]["forward_min_j"] >= 0.0 and summary["energy"]["backward_min_j"] >= 0.0
    finally:
        pane.close()


def test_a_recorded_person_drives_the_distributed_master_and_is_recorded_again(tmp_path):
    """`run --replay-input`: a recorded person (full push 5 s, a lean left, let go at 10 s)
    drives the distributed master on the wall clock, without a terminal; past the recording's
    last change with the hand at rest the person has let go for good: the master quits once
    the robot stands (exit 0, end_reason quit). `--record-input` on the same run writes the
    input the master ran on: the recording itself, tick for tick."""
    track = tmp_path / "person.jsonl"
    rows = [(0, 1.0, 0.0), (100, 1.0, 0.3), (120, 1.0, 0.0), (200, 0.0, 0.0)]
    track.write_text("".join(json.dumps({"tick": k, "speed": s, "turn": t}) + "\n" for k, s, t in rows))
    again, out = tmp_path / "again.jsonl", tmp_path / "run.json"
    r = subprocess.run(
        [sys.executable, "-m", "telehaptic", "run", "--map", "map1", "--replay-input", str(track)]
        + ["--record-input", str(again), "--no-recording", "--runs-dir", str(tmp_path), "--json", str(out)],
        capture_output=True,
        text=True,
        stdin=subprocess.DEVNULL,
        timeout=120,
    )
    assert r.returncode == 0, r.stdout + r.stderr
    summary = json.loads(out.read_text())
    assert summary["operator"] == "replay" and summary["end_reason"] == "quit", summary["end_reason"]
    # 10 s of a full push at up to 0.5 m/s, then the stop: the robot went some metres, and stood
    # before the quit was taken (the slave takes it only then)
    assert 3.0 < summary["path_length_m"] < 6.0 and 10.0 < summary["time_s"] < 20.0, summary
    assert summary["energy"]["forward_min_j"] >= 0.0 and summary["energy"]["backward_min_j"] >= 0.0
    assert again.read_text() == track.read_text()
