"""One source of truth for configuration: an option left unset takes the config's value,
--set works for every key, an option given beside --set wins (the documented rule),
and a session's merged configuration is saved with it and reads back the same."""

import json
import re
import subprocess
import sys

import pytest

from telehaptic.common.config_dict import config_to_dict
from telehaptic.configfile import config_toml, load_config


def _sim(*args):
    r = subprocess.run(
        [sys.executable, "-m", "telehaptic", "sim", "--map", "map2", "--json", "-", *args],
        capture_output=True,
        text=True,
    )
    assert r.returncode == 0, r.stderr
    return json.loads(r.stdout)


def test_set_reaches_the_session_for_rate_noise_deadband_and_time_limit():
    s = _sim(
        "--set",
        "session.rate_hz=100",
        "--set",
        "sonar.noise_std_m=0.1",
        "--set",
        "deadband.kind=relative",
        "--set",
        "deadband.epsilon=0.3",
        "--set",
        "session.time_limit_s=2.5",
        "--set",
        "link.delay_ms=50",
    )
    assert (s["rate_hz"], s["noise_m"], s["deadband"], s["delay_ms"]) == (100.0, 0.1, "relative:0.3", 50.0)
    assert s["timed_out"] and s["time_s"] == pytest.approx(2.5)
    assert s["streams"]["s2m_wave"]["samples"] == 250  # 2.5 s at 100 Hz
    assert s["streams"]["s2m_wave"]["sent"] < 250  # the band was on


def test_an_option_given_beside_set_wins_and_unset_options_change_nothing():
    s = _sim(
        "--set",
        "session.rate_hz=100",
        "--rate-hz",
        "50",
        "--set",
        "session.time_limit_s=1",
        "--deadband",
        "constant:0.1",
        "--set",
        "deadband.kind=relative",
    )
    assert s["rate_hz"] == 50.0 and s["deadband"] == "constant:0.1"
    assert s["streams"]["s2m_wave"]["samples"] == 50


def test_config_file_layer_is_kept_when_no_option_is_given(tmp_path):
    f = tmp_path / "mine.toml"
    f.write_text("[session]\ntime_limit_s = 1.5\nrate_hz = 40.0\n[link]\ndelay_ms = 100.0\n")
    s = _sim("--config", str(f))
    assert (s["rate_hz"], s["delay_ms"], s["time_s"]) == (40.0, 100.0, 1.5)


def test_saved_configuration_reads_back_to_the_same_config(tmp_path):
    cfg = load_config(overrides=["link.outages_s=[[1.0, 2.5]]", "prf.a_max=1.25", "transport.listen=['tcp/x:1']"])
    f = tmp_path / "config.toml"
    f.write_text(config_toml(cfg))
    again = load_config([f])
    assert again == cfg and config_to_dict(again)["link"]["outages_s"] == [[1.0, 2.5]]


@pytest.mark.parametrize(
    "value, message",
    [("[[2.0, 1.0]]", "link.outages_s"), ("[1.0]", "link.outages_s"), ("[[0, 1, 2]]", "link.outages_s")],
)
def test_bad_outage_windows_are_refused(value, message):
    from telehaptic.common.errors import ConfigError

    with pytest.raises(ConfigError, match=message):
        load_config(overrides=[f"link.outages_s={value}"])


def test_result_files_are_readable_by_others(tmp_path):
    import os
    import stat

    out = tmp_path / "s.json"
    old = os.umask(0o022)
    try:
        r = subprocess.run(
            [sys.executable, "-m", "telehaptic", "sim", "--time-limit", "1", "--json", str(out)],
            capture_output=True,
            text=True,
        )
    finally:
        os.umask(old)
    assert r.returncode == 0, r.stderr
    assert stat.S_IMODE(out.stat().st_mode) == 0o644


def _another(value, meta):
    """An allowed value of a config field other than `value` (or `value` if there is none)."""
    kind = meta["kind"]
    if kind == "bool":
        return not value
    if kind == "choice":
        return next((c for c in meta["choices"] if c != value), value)
    if kind in ("text", "path"):
        return value + "x" if value else "other"
    if kind == "texts":
        return ["tcp/127.0.0.1:1"]
    if kind == "windows":
        return [[1.0, 2.0]]
    if kind in ("num", "int"):
        lo, hi = meta.get("lo"), meta.get("hi")
        for cand in (value * 2, value + 1, value / 2):
            cand = int(cand) if kind == "int" else float(cand)
            if (
                cand != value
                and (lo is None or cand > lo or (cand == lo and not meta.get("lo_open")))
                and (hi is None or cand <= hi)
            ):
                return cand
    return value


def test_every_key_can_be_set_on_the_command_line():
    """--set works for every key of every section: each changed to another allowed value reads back."""
    import dataclasses

    from telehaptic.configfile import _toml_value

    cfg = load_config()
    changed = 0
    for section in dataclasses.fields(cfg):
        for f in dataclasses.fields(getattr(cfg, section.name)):
            value = config_to_dict(cfg)[section.name][f.name]
            new = _another(value, f.metadata)
            try:
                got = config_to_dict(load_config(overrides=[f"{section.name}.{f.name}={_toml_value(new)}"]))
            except Exception as exc:  # noqa: BLE001 - a cross-key rule (e.g. d_obs < sonar range) may refuse it
                assert "must" in str(exc), (section.name, f.name, exc)
                continue
            assert got[section.name][f.name] == new, (section.name, f.name)
            changed += new != value
    assert changed >= 78  # of 83 keys: all but the vectors and the cross-checked ones


def test_shipped_map_variants_resolve_by_name_and_nothing_outside_config_maps(tmp_path, monkeypatch):
    from telehaptic.common.errors import ConfigError
    from telehaptic.maps_io import load_map

    assert load_map("map1_wide", 0.267).name == "map1_wide"
    for width in (1.6, 2.0, 3.5):  # the corridor sweep: wall y = x + width / sqrt(2)
        spec = load_map(f"corridor/w{width:g}", 0.267)
        assert spec.walls[0].start[1] == pytest.approx(width / 2**0.5, abs=1e-4)
    monkeypatch.chdir(tmp_path)
    for bad in ("../defaults", "corridor/../../defaults", "nope"):
        with pytest.raises(ConfigError, match="not a shipped map"):
            load_map(bad, 0.267)


def test_version_and_help_say_defaults_and_show_examples():
    """--version names the package and wire protocol; each command's --help gives the
    defaults of its options and ends with examples that are real commands (issue 17)."""
    from telehaptic.cli.parser import EXAMPLES, build_parser
    from telehaptic.common.wire import VERSION

    r = subprocess.run([sys.executable, "-m", "telehaptic", "--version"], capture_output=True, text=True)
    assert r.returncode == 0 and r.stdout.strip().startswith("telehaptic ") and f"protocol {VERSION}" in r.stdout
    r = subprocess.run([sys.executable, "-m", "telehaptic", "netem", "--help"], capture_output=True, text=True)
    assert "--report-every-s S    how often --report is rewritten (default: 5.0)" in r.stdout
    assert r.stdout.rstrip().endswith("--report netem.json")
    r = subprocess.run([sys.executable, "-m", "telehaptic", "master", "--help"], capture_output=True, text=True)
    assert "spawns none" in r.stdout and "(default: map1)" in r.stdout
    parser = build_parser()
    for text in EXAMPLES.values():  # every example parses as the command line it shows
        for line in text.replace("\\\n", " ").splitlines()[1:]:
            command = line.split(":", 1)[1] if line.lstrip().startswith(("robot:", "operator:", "then:")) else line
            words = re.split(r"\s{2,}", command.strip())[0].split()  # a comment follows two spaces
            assert words[0] == "telehaptic", line
            parser.parse_args(words[1:])
