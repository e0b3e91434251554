"""Named profiles over the defaults (config/profiles/, --profile): the thesis profile is the
thesis's protocol as config/experiments/thesis.toml merged it before profiles existed, to
the key; every command takes --profile; summaries and results rows name the profile and the
merged configuration's hash."""

import json
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

from telehaptic.common.config_dict import config_to_dict
from telehaptic.common.errors import ConfigError
from telehaptic.configfile import config_hash, config_toml, load_config, profile_hash, profile_names, read_profile

DATA = Path(__file__).resolve().parent / "data"
ROOT = Path(__file__).resolve().parents[2]


def _flat(cfg):
    return {f"{s}.{k}": v for s, body in config_to_dict(cfg).items() for k, v in body.items()}


def test_the_thesis_profile_is_the_thesis_toml_merge_of_before():
    """Every key the old merge had is equal; a key added since is pinned by the profile itself
    (so a new default cannot leak into the thesis's protocol unnoticed)."""
    before = tomllib.loads((DATA / "thesis_profile_before.toml").read_text())
    old = {f"{s}.{k}": v for s, body in before.items() for k, v in body.items()}
    now = _flat(load_config(profile="thesis"))
    old = {k: list(v) if isinstance(v, tuple) else v for k, v in old.items()}
    now = {k: list(v) if isinstance(v, tuple) else v for k, v in now.items()}
    assert {k: now[k] for k in old} == old
    pinned = tomllib.loads((ROOT / "config" / "profiles" / "thesis.toml").read_text())
    named = {f"{s}.{k}" for s, body in pinned.items() if isinstance(body, dict) for k in body}
    assert set(now) - set(old) <= named, "a key new since the thesis profile was made: pin it in thesis.toml"


def test_the_defaults_differ_from_the_thesis_where_the_project_chose_otherwise():
    default, thesis = _flat(load_config()), _flat(load_config(profile="thesis"))
    differ = {k for k in default if default[k] != thesis[k]}
    assert {"deadband.omega_radps", "deadband.guide_heading_deg", "sonar.median_window", "link.exact"} <= differ
    assert {"vfh.force_lowpass_s", "transport.wave_refresh_links", "operator.heading"} <= differ
    dense = _flat(load_config(profile="dense"))
    assert {k for k in default if default[k] != dense[k]} == {"deadband.omega_radps", "deadband.guide_heading_deg"}


def test_profiles_are_listed_described_and_hashed():
    assert profile_names()[0] == "default" and {"thesis", "dense"} <= set(profile_names())
    for name in profile_names():
        description, layer = read_profile(name)
        assert description and (layer is None) == (name == "default")
    hashes = {profile_hash(n) for n in profile_names()}
    assert len(hashes) == len(profile_names()) and all(len(h) == 8 for h in hashes)


def test_an_unknown_profile_is_one_line_naming_the_known_ones():
    with pytest.raises(ConfigError, match="--profile thesys: no such profile .did you mean 'thesis'.*known: default, "):
        load_config(profile="thesys")
    for argv in (["sim", "--profile", "../defaults"], ["config", "--profile", "nope"], ["run", "--profile", "x"]):
        r = subprocess.run([sys.executable, "-m", "telehaptic", *argv], capture_output=True, text=True, timeout=60)
        assert r.returncode == 2 and r.stderr.count("\n") == 1 and "known: default, dense, thesis" in r.stderr


def test_the_hash_follows_every_key_and_survives_a_round_trip(tmp_path):
    cfg = load_config()
    assert config_hash(load_config(overrides=["prf.a_max=2.5"])) != config_hash(cfg)
    saved = tmp_path / "config.toml"
    saved.write_text(config_toml(load_config(profile="thesis", overrides=["prf.a_max=2.5"])))
    again = load_config([saved])
    assert config_hash(again) == config_hash(load_config(profile="thesis", overrides=["prf.a_max=2.5"]))


def test_every_command_takes_a_profile_and_the_summary_names_it(tmp_path):
    from telehaptic.cli.parser import build_parser

    parser = build_parser()
    for command in ("sim", "run", "slave", "master", "report", "config", "experiment"):
        extra = {"report": ["s.json"], "experiment": ["e.toml"]}.get(command, [])
        assert parser.parse_args([command, *extra, "--profile", "thesis"]).profile == "thesis"
    out = subprocess.run(
        [sys.executable, "-m", "telehaptic", "sim", "--profile", "dense", "--time-limit", "3", "--json", "-"],
        capture_output=True,
        text=True,
        timeout=60,
    )
    s = json.loads(out.stdout)
    # the hash is the run's whole configuration: the profile and the options on it
    mine = config_hash(load_config(profile="dense", overrides=["session.time_limit_s=3.0"]))
    assert (s["profile"], s["config_hash"]) == ("dense", mine) and mine != profile_hash("dense")
    printed = subprocess.run(
        [sys.executable, "-m", "telehaptic", "config", "--profile", "dense"], capture_output=True, text=True, timeout=60
    ).stdout
    assert printed.startswith(f"# profile dense, config_hash {profile_hash('dense')}\n")


def test_an_experiment_names_its_profile_and_its_rows_record_it(tmp_path):
    from telehaptic.experiments.experiment_file import load_experiment
    from telehaptic.experiments.grid import run_experiment

    f = tmp_path / "e.toml"
    f.write_text(
        'name = "e"\n[defaults]\nmaps = ["map1"]\ntime_limit_s = 2.0\nprofile = "thesis"\n'
        '[[sets]]\nname = "a"\nruns = 1\n[[sets]]\nname = "b"\nruns = 1\nprofile = "dense"\n'
    )
    rows = run_experiment(load_experiment(f), tmp_path / "o", lambda: None, False)
    assert [r["summary"]["profile"] for r in rows] == ["thesis", "dense"]
    thesis = load_config(profile="thesis", overrides=["session.time_limit_s=2.0"])
    assert rows[0]["summary"]["config_hash"] == config_hash(thesis)
    overridden = load_experiment(f, profile="default")
    assert {dict(t.options)["profile"] for t in overridden.tasks} == {"default"}
    f.write_text(f.read_text().replace('profile = "dense"', 'profile = "densest"'))
    with pytest.raises(ConfigError, match=r"sets\[1\] \(b\): profile = densest: no such profile"):
        load_experiment(f)


def test_an_experiment_file_given_as_a_config_says_what_it_is():
    r = subprocess.run(
        [sys.executable, "-m", "telehaptic", "sim", "--config", str(ROOT / "config/experiments/ours.toml")],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert r.returncode == 2 and r.stderr.count("\n") == 1 and "an experiment file, not a configuration" in r.stderr


def test_an_experiment_s_figures_run_on_its_profile():
    """The traced runs of an experiment's figures (Fig. 5-1, 5-2, the paths) are made on the
    profile its first set names, not on the defaults."""
    from telehaptic.experiments.figures import PATH_RUNS, trace_runs

    ((_, _, summary),) = trace_runs(PATH_RUNS[:1], profile="thesis").values()
    assert summary["profile"] == "thesis" and summary["deadband_signal"] == "force"
