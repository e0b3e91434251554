"""The gamepad through SDL for real (pygame). No device can be plugged into these machines
(and the kernel has no uinput), so a session is driven by a virtual gamepad that SDL itself
attaches (tests/virtual_gamepad.py): pygame sees it like any other, its stick drives, and
the rumble SDL plays on it is read back. Also: the start's one clear line when SDL sees
none, and (through a terminal) that a session asked for a gamepad refuses before it
starts. The stick's meaning is tested in tests/master/test_keys.py; a person's recorded
input replays through the same Person in tests/system/test_person.py."""

import math
import os
import subprocess
import sys
import threading

import pytest

pygame = pytest.importorskip("pygame")


def test_no_gamepad_is_one_line_saying_what_to_do(monkeypatch):
    from telehaptic.common.errors import ConfigError
    from telehaptic.person.gamepad import open_gamepad

    monkeypatch.setenv("SDL_JOYSTICK_DEVICE", "/nonexistent")
    with pytest.raises(ConfigError, match="no gamepad found .* use --operator keyboard"):
        open_gamepad()


def test_a_gamepad_session_without_a_terminal_is_refused_in_one_line():
    r = subprocess.run(
        [sys.executable, "-m", "telehaptic", "sim", "--operator", "gamepad", "--realtime"],
        capture_output=True,
        text=True,
        stdin=subprocess.DEVNULL,
        timeout=60,
    )
    assert r.returncode == 2 and r.stderr.count("\n") == 1 and "needs a terminal" in r.stderr


class _Terminal:
    """A pseudo-terminal for the console (cbreak, the panel), its output drained in a thread."""

    def __init__(self) -> None:
        self.master_fd, self.tty_fd = os.openpty()
        self.keys_in = os.fdopen(os.dup(self.tty_fd), "r")
        self.out = os.fdopen(os.dup(self.tty_fd), "w")
        self.shown = bytearray()
        threading.Thread(target=self._drain, daemon=True).start()

    def _drain(self) -> None:
        while True:
            try:
                chunk = os.read(self.master_fd, 65536)
            except OSError:
                return
            if not chunk:
                return
            self.shown += chunk

    def type(self, text: str) -> None:
        os.write(self.master_fd, text.encode())


def test_a_virtual_gamepad_drives_map2_rumbles_at_the_sphere_and_its_release_stops_the_robot():
    """Issue 18's gamepad, end to end through SDL: a virtual device (SDL's own, the one kind
    these machines can have) pushed fully forward drives the robot down map 2; the rumble SDL
    plays on the device is the felt force, small in the open and strong at the sphere; the
    stick let go (it springs back), the robot stops; q then ends the session."""
    from telehaptic.configfile import load_config
    from telehaptic.drivers.sim import Trace, run_sim
    from telehaptic.maps_io import load_map
    from telehaptic.person.gamepad import GamepadConsole, open_gamepad
    from telehaptic.session import SessionOptions
    from tests.virtual_gamepad import VirtualGamepad

    rate_hz, release_tick, quit_tick = 20, 26 * 20, 30 * 20
    terminal = _Terminal()

    def stick(update: int) -> tuple[float, float]:
        if update == quit_tick:
            terminal.type("q")
        return (0.0, -1.0) if update < release_tick else (0.0, 0.0)  # up is forward

    pad = VirtualGamepad(stick)
    cfg = load_config(overrides=["operator.heading=local"])
    spec = load_map("map2", cfg.robot.body_radius_m)
    trace = Trace()
    opened = open_gamepad()
    assert opened.get_name() == VirtualGamepad.NAME.decode()
    console = GamepadConsole(cfg.operator.deadman_s, opened, keys_in=terminal.keys_in, out=terminal.out)
    with console:
        opts = SessionOptions(map="map2", operator="gamepad", rate_hz=rate_hz, time_limit_s=60)
        summary = run_sim(opts, cfg, spec, trace, console=console)
    assert summary["operator"] == "gamepad" and summary["end_reason"] == "quit"
    assert not summary["collided"] and summary["energy"]["backward_min_j"] >= 0.0
    v = trace.v_mps
    assert max(v[:release_tick]) > 0.3  # the stick drives
    gx, gy, _ = spec.goal
    to_goal = [math.hypot(gx - x, gy - y) for x, y in zip(trace.x_m, trace.y_m, strict=True)]
    # the rumble is the felt force at the device: k is the update (the tick) it was played after
    played = [(k - 1, low / 65535.0) for k, low, _ in pad.rumbles if low > 0 and 0 < k <= len(v)]
    assert played
    for k, strength in played:  # |F_m| against the full push k v_max (2 N), as the panel's bar
        assert strength == pytest.approx(min(abs(trace.force_m[k]) / 2.0, 1.0), abs=2e-3)
    under_way = [(s, to_goal[k]) for k, s in played if v[k] > 0.3 and k < release_tick]
    assert max(s for s, d in under_way if d > 9.0) < 0.1  # in the open: under 0.2 N
    assert max(s for s, d in under_way if d < 8.5) > 0.15  # at the sphere: over 0.3 N
    # let go: the robot stops within the dead-man time and a second of braking
    stop_by = release_tick + int((cfg.operator.deadman_s + 1.0) * rate_hz)
    assert v[release_tick - 1] > 0.2 and max(abs(x) for x in v[stop_by:quit_tick]) < 0.01
    assert "felt force F_m" in terminal.shown.decode(errors="replace")  # the panel beside the pad
