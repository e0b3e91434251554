"""What the two sides announce, and the one line that says how they disagree."""

import pytest

from telehaptic.common.errors import ConfigError
from telehaptic.link.agreement import announcement, decode_announcement, disagreement, encode_announcement
from telehaptic.maps_io import load_map, map_path
from tests.configs import replace_section


@pytest.fixture
def spec(cfg):
    return load_map("map1", cfg.robot.body_radius_m)


def test_the_same_session_agrees(cfg, spec):
    ours = announcement(cfg, spec, "slave", "s1")
    theirs = decode_announcement(encode_announcement(announcement(cfg, spec, "master", "s1")))
    assert disagreement(ours, theirs) is None


@pytest.mark.parametrize(
    "section, changes, words",
    [
        ("session", {"rate_hz": 50.0}, "session.rate_hz is 20.0 here but 50.0 on the master"),
        ("wave", {"b": 5.0}, "wave.b is 10.0 here but 5.0 on the master"),
        ("deadband", {"kind": "relative"}, "deadband is 'none' here but 'relative:0.2' on the master"),
        ("deadband", {"kind": "relative", "delta_min": 0.05}, "deadband is 'none' here"),
        # who closes the heading loop decides what the command and the guidance carry (issue 16)
        ("operator", {"heading": "measured"}, "operator.heading is 'local' here but 'measured' on the master"),
        # what the master makes of an unsent backward tick decides what the slave's band judges against
        (
            "deadband",
            {"predict": "echo", "omega_radps": 0.0, "guide_heading_deg": 0.0},
            "deadband.predict is 'hold' here but 'echo' on the master",
        ),
    ],
)
def test_each_parameter_that_passivity_needs_is_compared(cfg, spec, section, changes, words):
    ours = announcement(cfg, spec, "slave", "s1")
    theirs = announcement(replace_section(cfg, section, **changes), spec, "master", "s1")
    assert words in disagreement(ours, theirs)


def test_the_band_floor_matters_only_with_a_band(cfg, spec):
    rel = replace_section(cfg, "deadband", kind="relative")
    ours = announcement(rel, spec, "slave", "s1")
    theirs = announcement(replace_section(rel, "deadband", delta_min=0.05), spec, "master", "s1")
    assert "deadband.delta_min is 0.01 here but 0.05 on the master" in disagreement(ours, theirs)
    none_a = announcement(cfg, spec, "slave", "s1")
    none_b = announcement(replace_section(cfg, "deadband", delta_min=0.05), spec, "master", "s1")
    assert disagreement(none_a, none_b) is None


def test_session_map_and_protocol_are_compared(cfg, spec, tmp_path):
    ours = announcement(cfg, spec, "slave", "s1")
    assert "session is 's1' here but 's2'" in disagreement(ours, announcement(cfg, spec, "master", "s2"))
    other = load_map("map2", cfg.robot.body_radius_m)
    assert "map is 'map1' here but 'map2'" in disagreement(ours, announcement(cfg, other, "master", "s1"))
    moved = tmp_path / "map1.toml"  # the same name, another geometry
    moved.write_text(map_path("map1").read_text().replace("x = 8.8", "x = 8.7"))
    twin = load_map(str(moved), cfg.robot.body_radius_m)
    assert twin.name == spec.name and "geometry" in disagreement(ours, announcement(cfg, twin, "master", "s1"))
    assert "protocol version" in disagreement(ours, {**announcement(cfg, spec, "master", "s1"), "protocol": 1})


@pytest.mark.parametrize("data", [b"x" * 2000, b"\xff\xfe", b"[1, 2]", b'{"role": "master"}'])
def test_a_bad_announcement_is_one_config_error(data):
    with pytest.raises(ConfigError, match="announcement"):
        decode_announcement(data)


def test_which_streams_the_band_codes_is_compared(cfg, spec):
    ours = announcement(cfg, spec, "slave", "s1")
    theirs = announcement(replace_section(cfg, "deadband", directions="feedback"), spec, "master", "s1")
    assert "deadband_directions is 'both' here but 'feedback' on the master" in disagreement(ours, theirs)


def test_each_side_s_keep_alive_must_beat_the_other_s_watchdog(cfg, spec):
    """A coded stream goes every transport.heartbeat_s, which is the other side's
    watchdog's business: a master heartbeat of 0.45 s against a slave watchdog of 0.4 s
    would stop the robot between two of them."""
    coded = replace_section(cfg, "deadband", omega_radps=0.05, guide_heading_deg=5.0)
    slave = announcement(replace_section(coded, "transport", watchdog_s=0.4), spec, "slave", "s1")
    master = announcement(replace_section(coded, "transport", heartbeat_s=0.45), spec, "master", "s1")
    assert master["keep_alive_s"] == 0.45 and slave["keep_alive_s"] == 0.2
    why = disagreement(slave, master)
    assert "the master sends its command at least every 0.45 s, not below transport.watchdog_s = 0.4 s here" in why
    assert "this side sends its command at least every 0.45 s" in disagreement(master, slave)
    # uncoded, the command goes every tick whatever the heartbeat: they agree
    uncoded = replace_section(cfg, "deadband", omega_radps=0.0, guide_heading_deg=0.0)
    plain = announcement(replace_section(uncoded, "transport", heartbeat_s=0.45), spec, "master", "s1")
    assert plain["keep_alive_s"] == 0.05
    slave = announcement(replace_section(uncoded, "transport", watchdog_s=0.4), spec, "slave", "s1")
    assert disagreement(slave, plain) is None
