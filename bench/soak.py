"""Soak: distributed sessions back to back for --minutes, with random link faults
and a fuzzer on the slave's endpoint; reports what was survived.

    .venv/bin/python -m bench.soak [--minutes 10] [--seed 0]

Each session (`telehaptic run --insecure`, map1-3 and PRF/VFH+ in turn, TCP or UDP,
relative deadband 0.2; insecure, so that the fuzzer below can join: a paired session lets
no stranger in, tests/system/test_strangers.py) gets, through the relay's control port, outages of
0.3-10 s in a random direction, delay steps to 0.2-1 s and back, jitter and,
on UDP, Gilbert-Elliott bursts; meanwhile a Zenoh session connected straight
to the slave publishes hostile m2s messages (bench.hostile) at 20 Hz.
Printed at the end: sessions, goals, collisions (must be 0), outages
injected and robot stops, hostile messages sent and rejected, and the
minimum channel energy in each direction (must be >= 0), and the smallest
clearance any robot had. A session that collided, did not reach the goal or
came within 5 cm of an obstacle is kept in $TMPDIR/soak-session-N/ (reports,
role logs, faults.json with each fault's wall-clock start; with RUST_LOG set,
the roles' logs hold Zenoh's own).
"""

from __future__ import annotations

import argparse
import glob
import json
import shutil
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from bench.hostile import KINDS, hostile  # noqa: E402 - runs from a checkout: the path is set above
from telehaptic.common.wire import M2S as M2S_DIR  # noqa: E402 - runs from a checkout: the path is set above
from telehaptic.common.wire import CmdMsg, Frame, WaveMsg, encode_frame  # noqa: E402 - the path is set above
from telehaptic.link.transport import key  # noqa: E402 - runs from a checkout: the path is set above
from telehaptic.link.zenoh_config import zenoh_config  # noqa: E402
from telehaptic.netem.control import control as control_port  # noqa: E402 - runs from a checkout: the path is set above

M2S = ("m2s/frame",)  # the master's frames: the slave's only inbound key
NEAR_MISS_M = 0.05  # a session that came this close to an obstacle is kept too


def faults(ports: dict, rng: np.random.Generator, proto: str, stop: threading.Event, log: list) -> None:
    """Random faults through the relay's control port; each is logged as
    (kind, direction, length or value, wall-clock time it began)."""
    secret = Path(ports["control_secret_file"]).read_text().strip()

    def control(cmd: dict) -> dict:
        return control_port(ports["control"], cmd, secret=secret)

    while not stop.wait(float(rng.uniform(2.0, 6.0))):
        what = rng.choice(["outage", "delay", "jitter", "burst"] if proto == "udp" else ["outage", "delay", "jitter"])
        d = str(rng.choice(["m2s", "s2m", "both"]))
        at = time.time()  # to set beside the slave's t_ns series
        try:
            if what == "outage":
                length = float(rng.choice([0.3, 0.5, 2.0, 10.0]))
                control({"set": d, "outage": True})
                stop.wait(length)
                control({"set": d, "outage": False})
                log.append(("outage", d, length, at))
            elif what == "delay":
                delay_ms = round(float(rng.uniform(200, 1000)))
                control({"set": "both", "delay_ms": delay_ms})
                stop.wait(float(rng.uniform(1, 5)))
                control({"set": "both", "delay_ms": 200})
                log.append(("delay", "both", delay_ms, at))
            elif what == "jitter":
                jitter_ms = round(float(rng.uniform(5, 50)))
                control({"set": d, "jitter_ms": jitter_ms})
                stop.wait(float(rng.uniform(1, 5)))
                control({"set": d, "jitter_ms": 0})
                log.append(("jitter", d, jitter_ms, at))
            else:
                control({"set": d, "burst": [0.05, 0.2]})
                stop.wait(float(rng.uniform(2, 6)))
                control({"set": d, "burst": None})
                log.append(("burst", d, 0.2, at))
        except OSError:
            return  # the session ended: the relay is gone


def fuzz(
    slave_port: int, proto: str, session: str, rng: np.random.Generator, stop: threading.Event, sent: dict
) -> None:
    """Hostile m2s frames straight to the slave. Peers do not forward for each other,
    so a fuzzer connected only to the slave sees no m2s traffic: its payloads are made
    from a template frame (replay and out-of-order need a real one, so are left out)."""
    import zenoh

    z = zenoh.open(zenoh_config([], [f"{proto}/127.0.0.1:{slave_port}"]))
    deadline = time.monotonic() + 10
    while not z.info.peers_zid() and time.monotonic() < deadline:  # count only what can arrive
        time.sleep(0.05)
    pubs = {s: z.declare_publisher(key(session, s)) for s in M2S}
    now = time.time_ns()
    parts = (WaveMsg(1, 1, 1, now, (0.1,), 0.0), CmdMsg(1, 1, 1, now, 0.0))
    template = {"m2s/frame": encode_frame(Frame(M2S_DIR, 1, 1, 1, now, parts))}
    kinds = [k for k in KINDS if k not in ("replay", "out_of_order")]
    k = 0
    while not stop.wait(0.05):
        for s in M2S:
            try:
                pubs[s].put(hostile(kinds[k % len(kinds)], template[s], M2S_DIR, rng))
                sent[s] += 1
            except Exception:  # noqa: BLE001 - the slave went away at the end
                pass
        k += 1
    z.close()


def soak(minutes: float, seed: int, only: str | None = None) -> dict[str, float]:
    """Sessions back to back for `minutes`; the totals (the module's docstring)."""
    rng = np.random.default_rng(seed)
    end = time.monotonic() + 60 * minutes
    totals: dict[str, float] = {
        "sessions": 0,
        "goals": 0,
        "collisions": 0,
        "outages": 0,
        "stops": 0,
        "hostile_sent": 0,
        "hostile_rejected": 0,
        "forward_min_j": 0.0,
        "backward_min_j": 0.0,
        "other_faults": 0,
        "min_clearance_m": float("inf"),
    }
    n = 0
    while time.monotonic() < end:
        proto = ("tcp", "udp")[n % 2]
        m, alg = f"map{1 + n % 3}", ("prf", "vfh")[(n // 3) % 2]
        if only:
            m, alg, proto = only.split(",")
        with tempfile.TemporaryDirectory() as d:
            p = subprocess.Popen(
                [
                    str(ROOT / ".venv/bin/telehaptic"),
                    "run",
                    "--runs-dir",
                    d,
                    "--map",
                    m,
                    "--algorithm",
                    alg,
                    "--transport",
                    proto,
                    "--delay-ms",
                    "200",
                    "--deadband",
                    "relative:0.2",
                    "--time-limit",
                    "150",
                    "--no-recording",
                    "--seed",
                    str(n),
                    "--insecure",  # so that the stranger's hostile frames reach the frames' own checks
                ],
                stdout=subprocess.PIPE,
                stderr=subprocess.PIPE,
                text=True,
            )
            while not glob.glob(f"{d}/2*/pids.json") and p.poll() is None:
                time.sleep(0.1)
            if not glob.glob(f"{d}/2*/ports.json"):
                _, err = p.communicate()
                raise SystemExit(f"session {n} did not start: {err.strip()}")
            ports = json.loads(Path(glob.glob(f"{d}/2*/ports.json")[0]).read_text())
            stop, sent = threading.Event(), {s: 0 for s in M2S}
            log: list[tuple] = []
            rng_faults, rng_fuzz = rng.spawn(2)  # a Generator is not shared between threads
            threads = [
                threading.Thread(target=faults, args=(ports, rng_faults, proto, stop, log)),
                threading.Thread(target=fuzz, args=(ports["slave"], proto, ports["session"], rng_fuzz, stop, sent)),
            ]
            time.sleep(3.0)
            for t in threads:
                t.start()
            p.communicate(timeout=400)
            stop.set()
            for t in threads:
                t.join()
            s = json.loads(Path(glob.glob(f"{d}/2*/summary.json")[0]).read_text())
            if s["collided"] or not s["reached_goal"] or s["min_clearance_m"] < NEAR_MISS_M:  # to look at
                keep = Path(tempfile.gettempdir()) / f"soak-session-{n}"
                shutil.copytree(Path(glob.glob(f"{d}/2*/summary.json")[0]).parent, keep, dirs_exist_ok=True)
                (keep / "faults.json").write_text(json.dumps(log))
                print(
                    f"  kept in {keep}: {s.get('collision') or s.get('end_reason')}, "
                    f"clearance {s['min_clearance_m']:.3f} m",
                    flush=True,
                )
        totals["sessions"] += 1
        totals["goals"] += int(s["reached_goal"])
        totals["collisions"] += int(s["collided"])
        totals["outages"] += sum(1 for f in log if f[0] == "outage")
        totals["other_faults"] += sum(1 for f in log if f[0] != "outage")
        totals["stops"] += (s.get("stops") or {}).get("count", 0)
        totals["hostile_sent"] += sum(sent.values())
        totals["hostile_rejected"] += s["frames"]["m2s"]["rejected"]
        totals["forward_min_j"] = min(totals["forward_min_j"], s["energy"]["forward_min_j"])
        totals["backward_min_j"] = min(totals["backward_min_j"], s["energy"]["backward_min_j"])
        totals["min_clearance_m"] = min(totals["min_clearance_m"], s["min_clearance_m"])
        print(
            f"session {n}: {m} {alg} {proto}: {'goal' if s['reached_goal'] else s.get('end_reason')} "
            f"in {s['time_s']:.1f} s, faults {[f[:3] for f in log]}, hostile {sum(sent.values())}",
            flush=True,
        )
        n += 1
    return totals


def soak_table(minutes: float = 10.0, seed: int = 0) -> str:
    """The totals of a soak as a table row."""
    t = soak(minutes, seed)
    head = (
        "| minutes | sessions | goals | collisions | outages injected / robot stops | other faults "
        "| hostile sent / rejected | channel energy min J | smallest clearance m |"
    )
    row = (
        f"| {minutes:g} | {t['sessions']:.0f} | {t['goals']:.0f} | {t['collisions']:.0f} "
        f"| {t['outages']:.0f} / {t['stops']:.0f} | {t['other_faults']:.0f} "
        f"| {t['hostile_sent']:.0f} / {t['hostile_rejected']:.0f} "
        f"| {t['forward_min_j']:.3f} / {t['backward_min_j']:.3f} | {t['min_clearance_m']:.3f} |"
    )
    return (
        f"`python -m bench.soak --minutes {minutes:g} --seed {seed}` (`run --insecure`: maps 1-3, PRF and VFH+, "
        "TCP and UDP in turn, 200 ms, relative 0.2):\n\n" + "\n".join([head, "|" + "---|" * 9, row]) + "\n"
    )


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--minutes", type=float, default=10.0)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--only", metavar="MAP,ALGORITHM,TRANSPORT", help="e.g. map3,vfh,udp: every session alike")
    args = ap.parse_args()
    totals = soak(args.minutes, args.seed, args.only)
    print(json.dumps(totals, indent=2))
    return 0 if totals["collisions"] == 0 and totals["forward_min_j"] >= 0 and totals["backward_min_j"] >= 0 else 1


if __name__ == "__main__":
    sys.exit(main())
