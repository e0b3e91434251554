"""A person's keys: what a terminal sends, what counts as held, and the dead-man rule."""

import pytest

from telehaptic.common.automaton import State
from telehaptic.common.wire import GuideMsg
from telehaptic.master.keys import HeldKeys, parse_keys
from telehaptic.master.operators import HandInput, Person


def test_arrows_wasd_space_and_quit_are_read_and_the_rest_skipped():
    assert parse_keys(b"\x1b[A\x1b[D\x1bOBwasd xq\x03") == [
        "up", "left", "down", "up", "left", "down", "right", "stop", "quit", "quit"
    ]  # fmt: skip
    assert parse_keys(b"\x1b[Z9") == []  # an unknown sequence, a digit


def test_a_key_is_held_while_its_repeats_come_and_let_go_after_the_dead_man_time():
    keys = HeldKeys(0.6).press("up", 0.0)
    assert keys.input(0.5) == HandInput(1.0, 0.0)
    keys = keys.press("up", 0.55).press("left", 0.6)  # the terminal's repeat; a turn beside it
    assert keys.input(1.1) == HandInput(1.0, 1.0)
    assert keys.input(1.16) == HandInput(0.0, 1.0)  # over 0.6 s since the last "up": speed let go
    assert keys.input(1.21) == HandInput(0.0, 0.0)  # and the turn
    assert keys.press("down", 2.0).input(2.0) == HandInput(-1.0, 0.0)  # the opposite key turns it round
    assert keys.press("up", 3.0).press("stop", 3.1).input(3.1) == HandInput(0.0, 0.0)  # space: both go


def _guide(cap):
    return GuideMsg(1, 1, 0, 0, 0.5, int(State.NO_OBSTACLE), cap, 1.0, 1.0, 0.0, 0.0)


def test_a_persons_hand_drives_the_same_wheel_and_lets_go_to_rest(cfg):
    person = Person(cfg.wheel, cfg.robot, 0.5, 1.5, "keyboard")
    act, _ = person.act(None, None, 0.0, 0.05, HandInput(1.0, -1.0))
    k = cfg.wheel.hand_gain_nspm
    assert act.hand_force_n == pytest.approx(k * 0.5)  # pulls towards v_max before any guidance
    act, _ = person.act(None, _guide(cap=0.2), 0.0, 0.05, HandInput(1.0, -1.0))
    assert act.hand_force_n == pytest.approx(k * 0.2)  # a full push: the speed the robot may go now
    assert act.omega_radps == pytest.approx(-cfg.robot.max_turn_rate_radps) and act.heading_offset_rad == -1.5
    act, _ = person.act(None, None, 0.3, 0.05, None)  # no input: the hand brings the wheel to rest
    assert act.hand_force_n == pytest.approx(-k * 0.3) and act.omega_radps == 0.0 and act.heading_offset_rad == 0.0


def test_a_recorded_track_holds_each_input_until_the_next_and_reads_back(tmp_path):
    from telehaptic.common.errors import ConfigError
    from telehaptic.master.keys import InputTrack
    from telehaptic.person.keyboard import read_track, write_track

    track = InputTrack()
    for k, hand in enumerate([HandInput(), HandInput(1.0, 0.0), HandInput(1.0, 0.0), HandInput(0.0, -1.0)]):
        track = track.then(k, hand)
    assert track.changes == ((1, 1.0, 0.0), (3, 0.0, -1.0))  # only the changes are kept
    assert [track.at(k) for k in (0, 2, 9)] == [HandInput(), HandInput(1.0, 0.0), HandInput(0.0, -1.0)]
    path = tmp_path / "keys.jsonl"
    write_track(str(path), track)
    assert read_track(str(path)) == track
    path.write_text('{"tick": 3, "speed": 1, "turn": 0}\n{"tick": 2, "speed": 1, "turn": 0}\n')
    with pytest.raises(ConfigError, match=":2: ticks must rise"):
        read_track(str(path))
    path.write_text("hello\n")
    with pytest.raises(ConfigError, match=":1: not a recorded input line"):
        read_track(str(path))


def test_the_stick_drives_up_forward_left_left_with_a_deadzone_and_the_force_rumbles():
    from telehaptic.master.keys import rumble_strength, stick_input

    assert stick_input(0.05, -0.08, 0.12) == HandInput()  # a resting stick's drift
    assert stick_input(0.0, -1.0, 0.12) == HandInput(1.0, 0.0)  # pushed up (SDL's y is down): forward
    assert stick_input(-1.0, 0.0, 0.12) == HandInput(0.0, 1.0)  # pushed left: a left turn
    half = stick_input(0.0, -0.56, 0.12).speed
    assert half == pytest.approx(0.5)  # rescaled from the deadzone's edge to full tilt
    assert rumble_strength(-1.0, 2.0) == 0.5 and rumble_strength(5.0, 2.0) == 1.0 and rumble_strength(1.0, 0.0) == 0.0
