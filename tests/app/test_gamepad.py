"""The gamepad through SDL for real (pygame): no device is attached on these machines, so
what can be checked is the start's one clear line when SDL sees none, and (through a
terminal) that a session asked for a gamepad refuses before it starts. The stick's
meaning is tested in tests/master/test_keys.py; a person's recorded input replays through
the same Person in tests/system/test_person.py."""

import subprocess
import sys

import pytest

pygame = pytest.importorskip("pygame")


def test_no_gamepad_is_one_line_saying_what_to_do(monkeypatch):
    from telehaptic.common.errors import ConfigError
    from telehaptic.gamepad import open_gamepad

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
