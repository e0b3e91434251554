"""Link faults injected mid-run through the relay's control port, on real
processes: outages in each direction, delay steps and jitter, Gilbert-Elliott
loss bursts on UDP. The sessions run side by side (one module fixture) to keep
`make test` short; each test then checks one of them. Figures: docs/reliability.md."""

import glob
import json
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from telehaptic.netem.relay import control

pytestmark = pytest.mark.system
WATCHDOG_S = 0.5
DELAY_S = 0.2
TICK_S = 0.05

# (seconds after the robot is under way, relay command); the outage ends are written out
SCRIPTS = {
    "m2s_outages": (["--transport", "tcp", "--deadband", "relative:0.2"], [
        (0.0, {"set": "m2s", "outage": True}), (0.5, {"set": "m2s", "outage": False}),
        (3.0, {"set": "m2s", "outage": True}), (5.0, {"set": "m2s", "outage": False}),
        (8.0, {"set": "m2s", "outage": True}), (18.0, {"set": "m2s", "outage": False})]),
    "s2m_outages_and_delay_steps": (["--transport", "tcp", "--deadband", "relative:0.2"], [
        (0.0, {"set": "s2m", "outage": True}), (0.5, {"set": "s2m", "outage": False}),
        (3.0, {"set": "s2m", "outage": True}), (5.0, {"set": "s2m", "outage": False}),
        (8.0, {"set": "s2m", "outage": True}), (18.0, {"set": "s2m", "outage": False}),
        (21.0, {"set": "both", "delay_ms": 1000}), (26.0, {"set": "both", "delay_ms": 200})]),
    "udp_bursts_jitter_no_deadband": (["--transport", "udp", "--deadband", "none"], [
        # Gilbert-Elliott: P_GB 0.05, P_BG 0.2 -> 20 % of the time in the bad state (all lost there)
        (0.0, {"set": "both", "burst": [0.05, 0.2]}),
        (4.0, {"set": "both", "jitter_ms": 50, "delay_ms": 1000}),
        (9.0, {"set": "both", "jitter_ms": 50, "delay_ms": 200}),
        (14.0, {"set": "both", "jitter_ms": 0, "burst": None})]),
}


def _session(tmp_path: Path, name: str, args: list[str], script: list) -> dict:
    d = tmp_path / name
    d.mkdir()
    proc = subprocess.Popen([sys.executable, "-m", "telehaptic", "run", "--runs-dir", str(d), "--map", "map1",
                             "--delay-ms", "200", "--time-limit", "150", "--no-recording", *args],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 60
    while not glob.glob(f"{d}/*/pids.json") and time.monotonic() < deadline:
        time.sleep(0.1)
    (ports_file,) = glob.glob(f"{d}/*/ports.json")
    port = json.loads(Path(ports_file).read_text())["control"]
    time.sleep(5.0)                                   # roles up (~2 s), the robot under way
    t0 = time.time_ns()
    applied = []
    for at_s, cmd in script:
        while time.time_ns() < t0 + at_s * 1e9:
            time.sleep(0.01)
        assert control(port, cmd) == {"ok": True}
        applied.append((time.time_ns(), cmd))
    stats = control(port, {"stats": True})
    out, err = proc.communicate(timeout=240)
    run_dir = Path(ports_file).parent
    return {"code": proc.returncode, "err": err, "applied": applied, "relay": stats,
            "summary": json.loads((run_dir / "summary.json").read_text()),
            "slave": json.loads((run_dir / "slave.json").read_text())}


@pytest.fixture(scope="module")
def sessions(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("faults")
    results: dict[str, dict] = {}

    def one(name: str) -> None:
        try:
            results[name] = _session(tmp, name, *SCRIPTS[name])
        except Exception as exc:  # noqa: BLE001 - reported by the test that needs it
            results[name] = {"error": repr(exc)}
    threads = [threading.Thread(target=one, args=(n,)) for n in SCRIPTS]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    return results


def _safe_and_done(r):
    assert "error" not in r, r.get("error")
    s = r["summary"]
    print(f"\n{s['transport']} {s['deadband']}: goal {s['reached_goal']} in {s['time_s']:.2f} s, collided "
          f"{s['collided']}, energy min {s['energy']}, stops {s['stops']}, stopped {s['watchdog_stopped_s']} s, "
          f"transparency RMSE {s['transparency_rmse_n']:.3f} N, relay m2s {r['relay']['m2s']['dropped']} dropped "
          f"of {r['relay']['m2s']['packets_in']}, s2m {r['relay']['s2m']['dropped']} of {r['relay']['s2m']['packets_in']}")
    assert r["code"] == 0, r["err"]
    assert s["reached_goal"] and not s["collided"], (s["end_reason"], s["time_s"])
    assert s["energy"]["forward_min_j"] >= 0.0 and s["energy"]["backward_min_j"] >= 0.0, s["energy"]
    return s


def _outage_windows(applied, direction):
    starts = [t for t, c in applied if c.get("set") == direction and c.get("outage") is True]
    ends = [t for t, c in applied if c.get("set") == direction and c.get("outage") is False]
    return list(zip(starts, ends))


def _assert_still_in_outages(r, direction, bound_s):
    """The robot moves on no tick from bound_s after each outage in `direction` began to
    its end (outages shorter than bound_s are the watchdog's tolerance); prints, for
    docs/reliability.md, when it stood still to the end in each."""
    series = r["slave"]["series"]
    ticks = list(zip(series["t_ns"], series["v_mps"]))
    for start, end in _outage_windows(r["applied"], direction):
        moving = [t for t, v in ticks if start <= t <= end and v != 0.0]
        onset = ((moving[-1] - start) / 1e9 + TICK_S) if moving else 0.0
        print(f"  {(end - start) / 1e9:.1f} s {direction} outage: robot still from {onset:.2f} s after it began")
        late = [t for t in moving if t >= start + bound_s * 1e9]
        assert not late, f"the robot moved {len(late)} ticks into a {(end - start) / 1e9:.1f} s {direction} outage"


def test_m2s_outages_stop_the_robot_within_the_watchdog_and_the_session_resumes(sessions):
    r = sessions["m2s_outages"]
    s = _safe_and_done(r)
    # the last command before the outage arrives DELAY_S after it began; the watchdog
    # stops the robot WATCHDOG_S later, at the next tick
    _assert_still_in_outages(r, "m2s", DELAY_S + WATCHDOG_S + 2 * TICK_S)
    # the 2 s and 10 s outages each stopped the robot once; the 0.5 s one may not
    # (the watchdog is 0.5 s): counted and timed in the summary
    assert s["stops"]["count"] >= 2 and s["stops"]["longest_s"] >= 9.0
    assert s["watchdog_stopped_s"] >= 2.0 + 9.0


def test_s2m_outages_stop_the_robot_and_delay_steps_stay_passive(sessions):
    r = sessions["s2m_outages_and_delay_steps"]
    s = _safe_and_done(r)
    # the last guidance reaches the master DELAY_S after the outage began; WATCHDOG_S
    # later it holds its commands (blind), the last one sent reaches the slave DELAY_S
    # after that, and the slave's watchdog stops the robot WATCHDOG_S later
    _assert_still_in_outages(r, "s2m", 2 * DELAY_S + 2 * WATCHDOG_S + 2 * TICK_S)
    print(f"  master without feedback {s['master_blind_s']:.2f} s")
    # the 2 s and the 10 s outage each stopped it; the session came back by itself
    assert s["stops"]["count"] >= 2 and s["stops"]["longest_s"] >= 8.0
    assert s["master_blind_s"] >= 1.0 + 9.0


def test_udp_loss_bursts_and_jitter_without_deadband(sessions):
    r = sessions["udp_bursts_jitter_no_deadband"]
    s = _safe_and_done(r)
    lost = sum(r["relay"][d]["dropped"] for d in ("m2s", "s2m"))
    carried = sum(r["relay"][d]["packets_out"] for d in ("m2s", "s2m"))
    assert lost > 0.05 * (lost + carried)            # the bursts did drop packets (about 20 % while on)
