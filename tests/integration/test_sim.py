"""Simulated sessions on every map with both force generators (thesis Tables 5-1 ... 5-12 set-ups)."""

import json
import subprocess
import sys
from pathlib import Path

import pytest

from telehaptic.drivers.sim import Trace, run_sim
from telehaptic.maps_io import load_map
from telehaptic.session import SessionOptions

MAPS = ("map1", "map2", "map3")


@pytest.fixture(scope="module")
def specs(cfg):
    return {m: load_map(m, cfg.robot.body_radius_m) for m in MAPS}


def _check_passive(summary):
    assert summary["energy"]["forward_min_j"] >= 0.0 and summary["energy"]["backward_min_j"] >= 0.0


@pytest.mark.parametrize("algorithm", ["prf", "vfh"])
@pytest.mark.parametrize("map_name", MAPS)
@pytest.mark.parametrize("seed", [0, 7])
def test_reaches_goal_without_delay(cfg, specs, map_name, algorithm, seed):
    s = run_sim(SessionOptions(map=map_name, algorithm=algorithm, seed=seed), cfg, specs[map_name])
    assert s["reached_goal"] and not s["collided"], s["collision"]
    assert 15.0 < s["time_s"] < 45.0  # Tables 5-1 ... 5-3: 24-34 s
    assert 10.0 < s["path_length_m"] < 14.0  # a path of about 12 m (section 4-1-3)
    assert s["min_clearance_m"] > 0.0
    _check_passive(s)
    st = s["streams"]["s2m_wave"]
    assert st["sent"] == st["samples"] and st["reduction_pct"] == 0.0
    assert st["payload_bps"] == pytest.approx(32 * st["sent"] / s["time_s"], rel=1e-6)  # ~640 b/s


@pytest.mark.parametrize("algorithm", ["prf", "vfh"])
@pytest.mark.parametrize("map_name", MAPS)
def test_reaches_goal_with_200ms_delay(cfg, specs, map_name, algorithm):
    s = run_sim(SessionOptions(map=map_name, algorithm=algorithm, seed=3, delay_ms=200), cfg, specs[map_name])
    assert s["reached_goal"] and not s["collided"]
    _check_passive(s)


@pytest.mark.parametrize("theta_deg", [0, 45, 120])
def test_vfh_gets_past_a_sphere_it_starts_close_to(cfg, tmp_path, theta_deg):
    """Found by the soak: map3 with the robot 10 cm from its first sphere, the goal
    behind it, 200 ms of delay. With "at obstacle" on the front sonars only, unsafe
    turned the robot away, "no obstacle" steered it straight back, for good (the run
    timed out from every heading); seen by every sonar, it goes round."""
    text = (Path(__file__).resolve().parents[2] / "config/maps/map3.toml").read_text()
    start = "start = { x = 1.2, y = 1.2, theta_deg = 45.0 }"
    assert start in text
    trap = tmp_path / "map3_trap.toml"
    trap.write_text(text.replace(start, f"start = {{ x = 2.9, y = 3.0, theta_deg = {theta_deg} }}"))
    spec = load_map(str(trap), cfg.robot.body_radius_m)
    s = run_sim(SessionOptions(map=str(trap), algorithm="vfh", delay_ms=200, deadband="relative:0.2"), cfg, spec)
    assert s["reached_goal"] and not s["collided"] and s["time_s"] < 60.0, (s["time_s"], s["collision"])
    _check_passive(s)


@pytest.mark.parametrize("deadband", ["relative:0.2", "constant:0.1"])
@pytest.mark.parametrize("map_name", MAPS)
def test_prf_with_delay_and_deadband(cfg, specs, map_name, deadband):
    s = run_sim(SessionOptions(map=map_name, seed=1, delay_ms=200, deadband=deadband), cfg, specs[map_name])
    assert s["reached_goal"] and not s["collided"]
    _check_passive(s)
    st = s["streams"]["s2m_wave"]
    assert st["reduction_pct"] == pytest.approx(100 * (1 - st["sent"] / st["samples"]), abs=1e-3)
    assert st["reduction_pct"] > 80.0  # thesis: 95-97 % (Tables 5-7 ... 5-12)
    assert s["deadband"] == deadband


@pytest.mark.parametrize("algorithm", ["prf", "vfh"])
def test_1khz_wave_loop_with_20hz_perception(cfg, specs, algorithm):
    import dataclasses

    fast = dataclasses.replace(cfg, session=dataclasses.replace(cfg.session, perception_divider=50))
    # map 2 up to just past its first sphere: the avoidance at 1 kHz in about half the ticks
    short = str(Path(__file__).parents[1] / "system" / "short_map.toml")
    opts = SessionOptions(map=short, algorithm=algorithm, rate_hz=1000.0, delay_ms=200)
    s = run_sim(opts, fast, load_map(short, cfg.robot.body_radius_m))
    assert s["reached_goal"] and not s["collided"]
    _check_passive(s)
    cmd = s["streams"]["m2s_cmd"]
    # omega_m at cmd_rate_hz, not 1 kHz, from when the master first saw the robot (200 ms in)
    assert cmd["sent"] == pytest.approx(20 * (s["time_s"] - 0.2), abs=2)


def test_same_seed_same_bytes_other_seed_other_path(cfg, specs):
    opts = SessionOptions(
        map="map2", algorithm="vfh", seed=4, delay_ms=200, deadband="relative:0.2", noise_m=0.05, jitter_ms=5, loss=0.01
    )
    a = json.dumps(run_sim(opts, cfg, specs["map2"]))
    b = json.dumps(run_sim(opts, cfg, specs["map2"]))
    assert a == b
    ta, tb = Trace(), Trace()
    run_sim(SessionOptions(map="map1", seed=1), cfg, specs["map1"], ta)
    run_sim(SessionOptions(map="map1", seed=2), cfg, specs["map1"], tb)
    assert (ta.x_m[0], ta.y_m[0]) != (tb.x_m[0], tb.y_m[0])
    assert ta.x_m[-1] != tb.x_m[-1]


def test_collision_ends_the_run(cfg, tmp_path):
    """Driving straight at a wall with the automaton's guards shrunk to nothing: the run
    ends at the first contact and says what was hit."""
    import dataclasses

    from telehaptic.common.maps import map_from_dict

    spec = map_from_dict(
        {
            "name": "wall",
            "size_m": [6.0, 4.0],
            "start": {"x": 1.0, "y": 2.0, "theta_deg": 0.0},
            "goal": {"x": 5.5, "y": 2.0, "radius_m": 0.2},
            "walls": [{"from": [3.0, 0.0], "to": [3.0, 4.0], "thickness_m": 0.1}],
        },
        "t",
        0.267,
    )
    blind = dataclasses.replace(
        cfg, automaton=dataclasses.replace(cfg.automaton, d_obs_m=1e-3, d_min_m=1e-4, unsafe_release_m=1e-4)
    )
    s = run_sim(SessionOptions(seed=0), blind, spec)
    assert s["collided"] and not s["reached_goal"]
    c = s["collision"]
    assert c["hit"] == "wall 0" and c["x_m"] == pytest.approx(3.0 - 0.05 - 0.267, abs=0.05)
    assert s["time_s"] == c["time_s"]


def _cli(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "telehaptic", *args], capture_output=True, text=True, cwd=cwd)


def test_cli_sim_writes_the_contract_summary(tmp_path):
    out = tmp_path / "s.json"
    r = _cli("sim", "--map", "map1", "--delay-ms", "200", "--deadband", "relative:0.2", "--json", str(out))
    assert r.returncode == 0, r.stderr
    s = json.loads(out.read_text())
    for key in (
        "map",
        "algorithm",
        "seed",
        "delay_ms",
        "jitter_ms",
        "loss",
        "deadband",
        "noise_m",
        "rate_hz",
        "reached_goal",
        "collided",
        "timed_out",
        "time_s",
        "path_length_m",
        "min_clearance_m",
        "streams",
        "energy",
        "transparency_rmse_n",
    ):
        assert key in s
    for stream in ("m2s_wave", "s2m_wave"):
        assert set(s["streams"][stream]) >= {
            "samples",
            "sent",
            "reduction_pct",
            "payload_bps",
            "message_bps",
            "rejected",
        }
    assert s["reached_goal"] and "reached the goal" in r.stdout


MAP_ERRORS = [
    ('name = "x"\nsize_m = [5.0, 5.0]\ngoal = { x = 4.0, y = 4.0, radius_m = 0.2 }\n', "missing key 'map.start'"),
    (
        'name = "x"\nsize_m = [5.0, 5.0]\nstart = { x = 1.0, y = 1.0, theta_deg = 0.0 }\n'
        "goal = { x = 3.0, y = 3.0, radius_m = 0.2 }\n[[circles]]\ncenter = [3.0, 3.2]\nradius_m = 0.5\n",
        "goal (3, 3) is inside an obstacle",
    ),
    (
        'name = "x"\nsize_m = [5.0, 5.0]\nstart = { x = 6.0, y = 1.0, theta_deg = 0.0 }\n'
        "goal = { x = 3.0, y = 3.0, radius_m = 0.2 }\n",
        "start (6, 1) is outside the world",
    ),
    (
        'name = "x"\nsize_m = [5.0, 5.0]\nstart = { x = 1.0, y = 1.0, theta_deg = 0.0 }\n'
        "goal = { x = 3.0, y = 3.0, radius_m = 0.2 }\n[[walls]]\nfrom = [0.0, 1.1]\nto = [3.0, 1.1]\n"
        "thickness_m = 0.1\n",
        "leaves no room for the robot",
    ),
    (
        'name = "x"\nsize_m = [5.0, 5.0]\nstart = { x = 1.0, y = 1.0, theta_deg = 0.0, z = 2 }\n'
        "goal = { x = 3.0, y = 3.0, radius_m = 0.2 }\n",
        "unknown key 'start.z'",
    ),
    (
        'name = "x"\nsize_m = [5.0, "a"]\nstart = { x = 1.0, y = 1.0, theta_deg = 0.0 }\n'
        "goal = { x = 3.0, y = 3.0, radius_m = 0.2 }\n",
        "size_m[1] = 'a'",
    ),
    ("this is not toml", "not valid TOML"),
]


@pytest.mark.parametrize("text, message", MAP_ERRORS)
def test_bad_map_is_refused_with_one_line(tmp_path, text, message):
    f = tmp_path / "bad.toml"
    f.write_text(text)
    r = _cli("sim", "--map", str(f))
    assert r.returncode == 2
    assert message in r.stderr and r.stderr.count("\n") == 1 and "Traceback" not in r.stderr
    assert str(f) in r.stderr


@pytest.mark.parametrize(
    "args, message",
    [
        (["sim", "--map", "nowhere"], "not a shipped map"),
        (["sim", "--deadband", "relative:x"], "expected none, constant:D or relative:E"),
        (["sim", "--set", "prf.a_maxx=1"], "did you mean 'a_max'"),
        (["sim", "--rate-hz", "-5"], "--rate-hz"),
        (["sim", "--algorithm", "apf"], "invalid choice"),
        (["sim", "--loss", "2"], "--loss"),
        (["view", "/nonexistent/x.rrd"], "no such recording"),
        (["slave", "--map", "map1"], "no endpoint"),
        # a wildcard session would reach every session's keys
        (["slave", "--listen", "tcp/127.0.0.1:1", "--session", "*"], "--session '*': a session is"),
        (["master", "--connect", "tcp/127.0.0.1:1", "--session", "**"], "--session '**': a session is"),
        (["master", "--connect", "tcp/127.0.0.1:1", "--session", ""], "--session '': a session is"),
        (["slave", "--listen", "tcp/127.0.0.1:1", "--session", "a/b"], "--session 'a/b': a session is"),
        (["sim", "--set", "transport.session=$*"], "transport.session '$*': a session is"),
        (
            ["netem", "--listen", "tcp/127.0.0.1:1", "--forward", "udp/127.0.0.1:2"],
            "--listen is tcp but --forward is udp",
        ),
    ],
)
def test_bad_usage_exits_2_with_one_line(args, message):
    r = _cli(*args)
    assert r.returncode == 2 and message in r.stderr and r.stderr.count("\n") == 1, r.stderr


@pytest.mark.parametrize(
    "kind, text, message",
    [
        ("config", "[prf\nr_pz_m = 0.3\n", "not valid TOML"),
        ("config", "[prf]\nr_pz_mm = 0.3\n", "did you mean"),
        ("config", "[transport]\npeer_timeout_s = -1\n", "peer_timeout_s"),
        ("map", "name = 'x'\nsize_m = [10, 10]\n", "map"),
        ("map", "this is = not toml", "map"),
        ("map", "", "map"),
    ],
)
def test_bad_config_and_map_files_exit_2_with_one_line(tmp_path, kind, text, message):
    f = tmp_path / f"bad_{kind}.toml"
    f.write_text(text)
    for command in ("sim", "run"):
        args = [command, "--config", str(f)] if kind == "config" else [command, "--map", str(f)]
        r = _cli(*args, "--runs-dir", str(tmp_path / "runs")) if command == "run" else _cli(*args)
        assert r.returncode == 2 and r.stderr.count("\n") == 1 and "Traceback" not in r.stderr, r.stderr
        assert message in r.stderr or message == "map", r.stderr
        assert str(f.name) in r.stderr or kind == "config" and "peer_timeout_s" in r.stderr
    assert not (tmp_path / "runs").exists() or not list((tmp_path / "runs").iterdir())  # nothing started


def test_the_thesis_reading_codes_the_feedback_only(cfg, specs):
    """deadband.directions = "feedback" (section 4-2-1, Fig. 4-8): u_m goes every tick, v_s
    through the band; both channels stay passive, and without the forward band's hold the
    robot is not slowed (without the refresh that ends that hold: about 32.6 s -> 25 s on map 1)."""
    from tests.configs import replace_section

    opts = SessionOptions(map="map1", delay_ms=200, deadband="relative:0.2")
    held = replace_section(cfg, "transport", wave_refresh_s=0.0)
    both = run_sim(opts, held, specs["map1"])
    feedback = run_sim(opts, replace_section(held, "deadband", directions="feedback"), specs["map1"])
    assert both["deadband_directions"] == "both" and feedback["deadband_directions"] == "feedback"
    assert feedback["streams"]["m2s_wave"]["reduction_pct"] == 0.0
    assert both["streams"]["m2s_wave"]["reduction_pct"] > 90.0
    assert feedback["streams"]["s2m_wave"]["reduction_pct"] > 90.0
    assert feedback["reached_goal"] and feedback["time_s"] < both["time_s"] - 5.0
    _check_passive(feedback)


def test_a_refresh_on_every_link_ends_the_phantom_force(cfg, specs):
    """On map 1 F_s is 0 throughout, yet with the deadband the master's passive hold leaves a
    felt force and slows the robot. A wave refresh on an exact link too (transport.wave_refresh_links
    = "all", the default) removes it and stays passive."""
    import statistics

    from tests.configs import replace_section

    opts = SessionOptions(map="map1", delay_ms=200, deadband="relative:0.2")
    ideal = replace_section(cfg, "link", exact="ideal")
    held, refreshed = Trace(), Trace()
    lossy = run_sim(opts, replace_section(ideal, "transport", wave_refresh_links="lossy"), specs["map1"], held)
    every = run_sim(opts, ideal, specs["map1"], refreshed)
    assert max(held.force_s) == 0.0 and statistics.median(held.force_m) > 0.5  # felt, though nothing is near
    assert statistics.median(refreshed.force_m) < 0.05
    assert every["time_s"] < lossy["time_s"] - 5.0 and every["reached_goal"]
    assert every["streams"]["s2m_wave"]["reduction_pct"] > 90.0  # a sample a second costs ~5 %
    _check_passive(every)


def test_the_band_on_the_force_gives_the_thesis_direction_without_a_slowdown(cfg, specs):
    """deadband.signal = "force" (section 4-2-1): the band codes F_s, the port holds it, the wave
    goes every tick. On map 1 PRF's force (ahead only) stays 0 while VFH+'s follows the walls:
    PRF compresses far more than VFH+ (the thesis: 95 % against 42 %), the robot is not slowed,
    and the wave channel stays passive."""
    from tests.configs import replace_section

    # VFH+'s force as generated: the default's low-pass smooths the walls' force the thesis felt
    force = replace_section(replace_section(cfg, "vfh", force_lowpass_s=0.0), "deadband", signal="force")
    force = replace_section(force, "deadband", directions="feedback")
    runs = {}
    for algorithm in ("prf", "vfh"):
        plain = run_sim(SessionOptions(map="map1", algorithm=algorithm, delay_ms=200), cfg, specs["map1"])
        opts = SessionOptions(map="map1", algorithm=algorithm, delay_ms=200, deadband="relative:0.2")
        s = run_sim(opts, force, specs["map1"])
        assert s["deadband_signal"] == "force" and s["feedback"]["signal"] == "force"
        assert s["streams"]["s2m_wave"]["reduction_pct"] == 0.0  # the wave itself is not coded
        assert s["feedback"]["samples"] == s["streams"]["s2m_wave"]["samples"]
        assert s["reached_goal"] and s["time_s"] <= 1.05 * plain["time_s"]
        _check_passive(s)
        runs[algorithm] = s["feedback"]["reduction_pct"]
    assert runs["prf"] > 95.0 and runs["vfh"] < runs["prf"] - 20.0


def test_the_force_gate_holds_the_wave_and_is_passive_only_supervised(cfg, specs):
    """deadband.signal = "force_gate" (section 4-1-8's sentence): the band on F_s decides when
    v_s is sent and the master holds the wave between. On map 1 F_s stays 0 for PRF, so
    hardly anything is sent; a held wave does not carry the robot's speed back, so the operator
    feels its own motion as a force and the robot is slowed. The supervisor keeps it passive."""
    from tests.configs import replace_section

    # without the refresh, whose samples every 2 s would carry the speed back
    gate = replace_section(cfg, "deadband", signal="force_gate", directions="feedback")
    gate = replace_section(gate, "transport", wave_refresh_s=0.0)
    opts = SessionOptions(map="map1", delay_ms=200, deadband="relative:0.2")
    s = run_sim(opts, gate, specs["map1"])
    plain = run_sim(SessionOptions(map="map1", delay_ms=200), cfg, specs["map1"])
    assert s["feedback"] == {**s["feedback"], "signal": "force_gate"}
    assert s["streams"]["s2m_wave"]["reduction_pct"] > 99.0
    assert s["felt_force"]["rmse_n"] > 1.0 and s["felt_force"]["within_jnd_pct"] < 5.0
    assert s["reached_goal"] and s["time_s"] > 1.4 * plain["time_s"]
    _check_passive(s)


def test_the_summary_counts_the_wave_as_the_feedback_by_default(cfg, specs):
    s = run_sim(SessionOptions(map="map2", algorithm="vfh", delay_ms=200, deadband="relative:0.2"), cfg, specs["map2"])
    wave = s["streams"]["s2m_wave"]
    fb = s["feedback"]
    assert (fb["signal"], fb["samples"], fb["sent"]) == ("wave", wave["samples"], wave["sent"])
    assert fb["reduction_pct"] == wave["reduction_pct"] and fb["payload_bps"] == wave["payload_bps"]
    felt = s["felt_force"]
    assert felt["rmse_n"] == s["transparency_rmse_n"] and felt["jnd_n"] == 0.1
    assert 0.0 < felt["within_jnd_pct"] < 100.0


def test_a_coded_command_reaches_the_goal_without_a_watchdog_stop(cfg, specs):
    """deadband.omega_radps (0.05 by default): the command goes when it moved that far, else
    every 0.2 s; the robot gets there, the slave's watchdog never fires, fewer commands cross."""
    from tests.configs import replace_section

    opts = SessionOptions(map="map2", algorithm="vfh", delay_ms=200, deadband="relative:0.2")
    s = run_sim(opts, cfg, specs["map2"])
    plain = run_sim(opts, replace_section(cfg, "deadband", omega_radps=0.0), specs["map2"])
    assert s["reached_goal"] and not s["collided"] and s["watchdog_stopped_s"] == 0.0
    assert plain["streams"]["m2s_cmd"]["reduction_pct"] == 0.0
    assert s["streams"]["m2s_cmd"]["reduction_pct"] > 40.0
    assert s["time_s"] < 1.1 * plain["time_s"]
    _check_passive(s)


@pytest.mark.parametrize("map_name", MAPS)
def test_coded_guidance_and_command_reach_the_goal_and_nobody_goes_blind(cfg, specs, map_name):
    """The guidance's event rule (deadband.guide_heading_deg = 5) with the coded command: every
    map is reached without a collision, neither watchdog fires, most guidance is withheld."""
    from tests.configs import replace_section

    coded = replace_section(cfg, "deadband", omega_radps=0.05, guide_heading_deg=5.0)
    for algorithm in ("prf", "vfh"):
        opts = SessionOptions(map=map_name, algorithm=algorithm, delay_ms=200, deadband="relative:0.2")
        s = run_sim(opts, coded, specs[map_name])
        assert s["reached_goal"] and not s["collided"], (algorithm, s["collision"])
        assert s["watchdog_stopped_s"] == 0.0 and s["master_blind_s"] == 0.0
        assert s["streams"]["s2m_guide"]["reduction_pct"] > 40.0
        _check_passive(s)


def _input_cases(tmp):
    """Inputs that once gave "internal error", hung, or ran out of memory."""
    import os
    import re

    from telehaptic.maps_io import map_path

    fifo = tmp / "fifo.toml"
    os.mkfifo(fifo)
    nested = tmp / "nested.toml"
    nested.write_text("a = " + "[" * 5000 + "]" * 5000 + "\n")
    big = tmp / "big.toml"
    big.write_text(re.sub(r"size_m = \[[^\]]*\]", "size_m = [1e6, 1e6]", map_path("map2").read_text()))
    many = tmp / "many.toml"
    many.write_text(
        map_path("map2").read_text()
        + "".join(
            f"\n[[circles]]\ncenter = [{9.5 - (i % 20) * 0.01:.3f}, 0.3]\nradius_m = 0.001\n" for i in range(2100)
        )
    )
    huge = tmp / "huge.toml"
    smoke = (Path(__file__).resolve().parents[2] / "config/experiments/smoke.toml").read_text()
    huge.write_text(smoke.replace("runs = 2", "runs = 1000000000"))
    net = ["netem", "--listen", "tcp/127.0.0.1:1", "--forward", "tcp/127.0.0.1:2"]
    return [
        (["sim", "--map", str(fifo)], "not a regular file"),
        (["sim", "--config", str(fifo)], "not a regular file"),
        (["sim", "--config", "/dev/zero"], "not a regular file"),
        (["experiment", str(fifo), "--out", str(tmp / "o1")], "not a regular file"),
        (["sim", "--config", str(nested)], "nested too deeply"),
        (["sim", "--map", str(big), "--algorithm", "vfh"], "each side must be in (0, 500] m"),
        (["sim", "--map", str(many)], "at most 2000"),
        (["experiment", str(huge), "--out", str(tmp / "o2")], "at most 1,000,000 in one experiment"),
        (["sim", "--delay-ms", "1e308"], "link.delay_ms"),
        (["sim", "--time-limit", "1e308"], "session.time_limit_s"),
        (["run", "--rate-hz", "1e-300", "--runs-dir", str(tmp / "r")], "session.rate_hz"),
        (["sim", "--set", "link.rate_bps=1e-300"], "at least 1000 b/s"),
        ([*net, "--control", "127.0.0.1:abc"], "port in 1-65535"),
        ([*net, "--control", "127.0.0.1:99999"], "port in 1-65535"),
        ([*net, "--control", "127.0.0.1:7449"], "give --control-secret-file FILE"),
        (["slave", "--loss", "0.1", "--listen", "tcp/127.0.0.1:1"], "--loss: a slave drops nothing"),
        ([*net, "--report-every-s", "nan"], "--report-every-s nan"),
        ([*net, "--delay-ms", "1e308"], "delay_s must be a number in [0, 60]"),
        (["certs", "/proc/x"], "cannot write there"),
    ]


def test_bad_input_gives_one_line_and_exit_2_within_seconds(tmp_path):
    for args, message in _input_cases(tmp_path):
        try:
            r = subprocess.run([sys.executable, "-m", "telehaptic", *args], capture_output=True, text=True, timeout=20)
        except subprocess.TimeoutExpired:
            raise AssertionError(f"{args}: hung") from None
        assert r.returncode == 2 and message in r.stderr and r.stderr.count("\n") == 1, (args, r.stderr)
    assert not (tmp_path / "r").exists() or not list((tmp_path / "r").iterdir())  # nothing started
