"""`sim` predicts `run`: the same options give the same behaviour in both drivers (the same
nodes, and the same rule for what a node takes from its link: by default no link is exact,
so both run the playout's proof and the refresh). Three maps, 200 ms, relative 0.2, the
default profile: the distributed session's time to goal is the simulated one's within a
real link's jitter (a `sim` that took its constant delay as exact and refreshed nothing
would take map 1 in 32.65 s where `run` takes 24). Map 1 is `make run`'s session,
compared in tests/system/test_run.py; BENCHMARKS.md "sim predicts run" has the five seeds
of every pair."""

import json
import subprocess
import sys

import pytest

from telehaptic.configfile import load_config
from telehaptic.drivers.sim import run_sim
from telehaptic.maps_io import load_map
from telehaptic.session import SessionOptions

pytestmark = pytest.mark.system
PAIRS = (("map2", "vfh"), ("map3", "prf"))
TOLERANCE = 0.08  # two sessions at once on two cores: the loops' jitter moves the playout a tick


def sim_of(map_name, algorithm):
    """The simulated session with the options a distributed one of these tests ran."""
    cfg = load_config()
    opts = SessionOptions(map=map_name, algorithm=algorithm, delay_ms=200.0, deadband="relative:0.2")
    return run_sim(opts, cfg, load_map(map_name, cfg.robot.body_radius_m))


def test_run_takes_the_time_sim_predicts_on_maps_2_and_3(tmp_path):
    procs = {}
    for m, a in PAIRS:
        args = ["--map", m, "--algorithm", a, "--delay-ms", "200", "--deadband", "relative:0.2", "--no-recording"]
        procs[m] = subprocess.Popen(
            [sys.executable, "-m", "telehaptic", "run", *args]
            + ["--runs-dir", str(tmp_path / m), "--json", str(tmp_path / f"{m}.json")],
            stdout=subprocess.DEVNULL,
            stderr=subprocess.PIPE,
            text=True,
        )
    for m, a in PAIRS:
        _, err = procs[m].communicate(timeout=240)
        assert procs[m].returncode == 0, (m, err)
        run = json.loads((tmp_path / f"{m}.json").read_text())
        sim = sim_of(m, a)
        assert run["reached_goal"] and sim["reached_goal"], m
        assert (run["profile"], run["config_hash"]) == (sim["profile"], sim["config_hash"]), m
        assert abs(run["time_s"] / sim["time_s"] - 1.0) <= TOLERANCE, (m, run["time_s"], sim["time_s"])
        for d in ("m2s", "s2m"):  # both drivers ran the wave's playout, as on any real link
            assert run["playout"][d]["used"] and sim["playout"][d]["used"], (m, d)
