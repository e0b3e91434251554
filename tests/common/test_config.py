import dataclasses
import re

import pytest

from telehaptic.common.config_dict import config_from_dict, config_to_dict
from telehaptic.common.errors import ConfigError
from telehaptic.configfile import DEFAULTS, load_config, read_toml


def test_defaults_load_to_frozen_dataclasses(cfg):
    assert cfg.prf.a_max == 2.0 and cfg.prf.r_pz_m == 0.25  # Table 3-1
    assert cfg.vfh.mu == (5.0, 2.0, 2.0)  # section 4-1-6
    assert cfg.automaton.gains_k == (0.06, 0.2, 0.5, 1.0, 1.0, 0.5, 0.2, 0.06)
    assert cfg.wave.b == 10.0 and cfg.operator.kp == 3.0 and cfg.operator.kd == 0.2
    with pytest.raises(dataclasses.FrozenInstanceError):
        cfg.prf.a_max = 1.0  # type: ignore[misc]  # the point: a frozen config refuses it


def test_every_default_cites_the_thesis_or_says_choice():
    """Each key line in defaults.toml carries a comment (a section, table, eq. or CHOICE)."""
    for line in DEFAULTS.read_text().splitlines():
        if re.match(r"^[a-z_0-9]+\s*=", line):
            assert "#" in line, f"uncommented default: {line}"


def test_round_trip_through_dict(cfg):
    assert config_from_dict(config_to_dict(cfg)) == cfg


def test_unknown_key_names_file_key_and_suggestion(tmp_path):
    f = tmp_path / "mine.toml"
    f.write_text("[prf]\na_maxx = 3.0\n")
    with pytest.raises(ConfigError, match=r"mine\.toml: unknown key 'prf\.a_maxx' \(did you mean 'a_max'\?\)"):
        load_config([f])


def test_unknown_section(tmp_path):
    f = tmp_path / "mine.toml"
    f.write_text("[pfr]\na_max = 3.0\n")
    with pytest.raises(ConfigError, match=r"unknown section '\[pfr\]' \(did you mean 'prf'\?\)"):
        load_config([f])


@pytest.mark.parametrize(
    "override, allowed",
    [
        ("prf.a_max=-1", r"must be a number > 0\.0"),
        ("prf.shape='square'", r"must be one of 'linear', 'cosine', 'shifted_cosine'"),
        ("automaton.alpha=1.5", r"must be a number in \[0\.0, 1\.0\]"),
        ("vfh.s_max_sectors=2.5", r"must be an integer"),
        ("automaton.gains_k=[1, 2]", r"must be a list of 8 numbers"),
        ("wave.b=true", r"must be a number"),
        ("wave.b=nan", r"must be a number"),
    ],
)
def test_bad_value_names_layer_key_and_range(override, allowed):
    with pytest.raises(ConfigError, match=rf"^--set {re.escape(override)}: .* = .*: {allowed}"):
        load_config(overrides=[override])


def test_bad_value_in_file_names_that_file(tmp_path):
    f = tmp_path / "bad.toml"
    f.write_text("[wave]\nb = 0\n")
    with pytest.raises(ConfigError, match=r"bad\.toml: wave\.b = 0: must be a number > 0\.0"):
        load_config([f], overrides=["prf.a_max=3"])


def test_override_layers_over_files(tmp_path):
    f = tmp_path / "a.toml"
    f.write_text("[prf]\na_max = 3.0\n")
    assert load_config([f]).prf.a_max == 3.0
    assert load_config([f], ["prf.a_max=2.5"]).prf.a_max == 2.5
    assert load_config(overrides=["prf.shape=linear"]).prf.shape == "linear"  # bare string


def test_cross_field_rules():
    with pytest.raises(ConfigError, match="tau_low"):
        load_config(overrides=["vfh.tau_low=20"])
    with pytest.raises(ConfigError, match="360 must be a multiple"):
        load_config(overrides=["vfh.sector_deg=7"])
    # the echo predicts the backward wave: with the force coded there is no wave sample to predict
    with pytest.raises(ConfigError, match="deadband.predict = echo: .* needs deadband.signal = wave, not force"):
        load_config(overrides=["deadband.predict=echo", "deadband.signal=force"])


@pytest.mark.parametrize(
    "text, match",
    [
        ("[prf\n", "not valid TOML"),
    ],
)
def test_unreadable_files(tmp_path, text, match):
    f = tmp_path / "x.toml"
    f.write_text(text)
    with pytest.raises(ConfigError, match=match):
        read_toml(f)
    with pytest.raises(ConfigError, match="no such file"):
        read_toml(tmp_path / "missing.toml")


def test_missing_key_is_an_error():
    data = read_toml(DEFAULTS)
    del data["prf"]["psi"]
    with pytest.raises(ConfigError, match=r"missing key 'prf\.psi'"):
        config_from_dict(data, "x.toml")
