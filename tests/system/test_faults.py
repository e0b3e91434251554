"""Link faults injected mid-run through the relay's control port, on real processes:
what only processes, Zenoh and the relay can show - a session that resumes by itself
after outages over TCP (Zenoh's lease and redial through the relay), and one over UDP
through loss bursts, jitter and a delay step. The watchdog and refresh rules and their
stop bounds are the nodes' and are tested tick by tick on virtual time
(tests/integration/test_faults_sim.py). The sessions run side by side (one module
fixture) to keep `make test` short. Figures: docs/reliability.md."""

import glob
import json
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from telehaptic.netem.control import control
from tests.waiting import under_way

# one worker runs them all: they share the module's sessions (made once)
pytestmark = [pytest.mark.system, pytest.mark.xdist_group("faults")]
# (seconds after the robot is under way, relay command); the outage ends are written out
SCRIPTS = {
    "tcp_outages_and_delay_steps": (
        ["--transport", "tcp", "--deadband", "relative:0.2"],
        [
            (0.0, {"set": "m2s", "outage": True}),
            (10.0, {"set": "m2s", "outage": False}),
            (13.0, {"set": "s2m", "outage": True}),
            (15.0, {"set": "s2m", "outage": False}),
            (17.0, {"set": "both", "delay_ms": 1000}),
            (21.0, {"set": "both", "delay_ms": 200}),
        ],
    ),
    "udp_bursts_jitter_no_deadband": (
        ["--transport", "udp", "--deadband", "none"],
        [
            # Gilbert-Elliott: P_GB 0.05, P_BG 0.2 -> 20 % of the time in the bad state (all lost there)
            (0.0, {"set": "both", "burst": [0.05, 0.2]}),
            (4.0, {"set": "both", "jitter_ms": 50, "delay_ms": 1000}),
            (9.0, {"set": "both", "jitter_ms": 50, "delay_ms": 200}),
            (14.0, {"set": "both", "jitter_ms": 0, "burst": None}),
        ],
    ),
}


def _session(tmp_path: Path, name: str, args: list[str], script: list) -> dict:
    d = tmp_path / name
    d.mkdir()
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "telehaptic",
            "run",
            "--runs-dir",
            str(d),
            "--map",
            "map1",
            "--delay-ms",
            "200",
            "--time-limit",
            "150",
            "--no-recording",
            *args,
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    deadline = time.monotonic() + 60
    while not glob.glob(f"{d}/2*/pids.json") and time.monotonic() < deadline:
        time.sleep(0.1)
    (ports_file,) = glob.glob(f"{d}/2*/ports.json")
    ports = json.loads(Path(ports_file).read_text())
    port, secret = ports["control"], Path(ports["control_secret_file"]).read_text().strip()
    under_way(Path(ports_file).parent, 2.0)
    t0 = time.time_ns()
    applied = []
    for at_s, cmd in script:
        while time.time_ns() < t0 + at_s * 1e9:
            time.sleep(0.01)
        assert control(port, cmd, secret=secret) == {"ok": True}
        applied.append((time.time_ns(), cmd))
    stats = control(port, {"stats": True}, secret=secret)
    out, err = proc.communicate(timeout=240)
    run_dir = Path(ports_file).parent
    return {
        "code": proc.returncode,
        "err": err,
        "applied": applied,
        "relay": stats,
        "summary": json.loads((run_dir / "summary.json").read_text()),
        "slave": json.loads((run_dir / "slave.json").read_text()),
    }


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
    print(
        f"\n{s['transport']} {s['deadband']}: goal {s['reached_goal']} in {s['time_s']:.2f} s, collided "
        f"{s['collided']}, energy min {s['energy']}, stops {s['stops']}, stopped {s['watchdog_stopped_s']} s, "
        f"transparency RMSE {s['transparency_rmse_n']:.3f} N, relay m2s {r['relay']['m2s']['dropped']} dropped "
        f"of {r['relay']['m2s']['packets_in']}, s2m {r['relay']['s2m']['dropped']} of {r['relay']['s2m']['packets_in']}"
    )
    assert r["code"] == 0, r["err"]
    assert s["reached_goal"] and not s["collided"], (s["end_reason"], s["time_s"])
    assert s["energy"]["forward_min_j"] >= 0.0 and s["energy"]["backward_min_j"] >= 0.0, s["energy"]
    return s


def test_tcp_session_resumes_after_outages_in_each_direction_and_a_delay_step(sessions):
    s = _safe_and_done(sessions["tcp_outages_and_delay_steps"])
    # the 10 s m2s outage and the 2 s s2m one each stopped the robot; it went on by itself
    assert s["stops"]["count"] >= 2 and s["stops"]["longest_s"] >= 9.0, s["stops"]
    assert s["master_blind_s"] >= 1.0


def test_udp_loss_bursts_and_jitter_without_deadband(sessions):
    r = sessions["udp_bursts_jitter_no_deadband"]
    _safe_and_done(r)
    lost = sum(r["relay"][d]["dropped"] for d in ("m2s", "s2m"))
    carried = sum(r["relay"][d]["packets_out"] for d in ("m2s", "s2m"))
    assert lost > 0.05 * (lost + carried)  # the bursts did drop packets (about 20 % while on)
