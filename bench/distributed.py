"""Figures of distributed sessions for BENCHMARKS.md (bench/regen.py makes them).

    .venv/bin/python -m bench.distributed [latency] [loop]

latency  one-way latency the pipeline adds on top of the configured delay (Zenoh publisher
         -> relay -> subscriber, two Zenoh sessions, messages of 30 bytes), p50/p99, TCP and
         UDP: 500 messages 20 ms apart, and 100 messages 200 ms apart (a coded stream's
         heartbeat), express and batched
loop     `telehaptic run --rate-hz 1000` for 20 s, twice with telemetry and twice without,
         interleaved with a standalone loop that only sleeps to the next millisecond (the
         machine's floor, `standalone-loop`): each loop's period p50/p99/max and late ticks
"""

from __future__ import annotations

import json
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent


def latency_rows(period_s: float, count: int, cases: tuple) -> list[str]:
    """One-way latency beyond the configured delay; `cases`: (proto, via_relay, express)."""
    import socket

    import zenoh

    from telehaptic.link.endpoints import free_port
    from telehaptic.link.zenoh_config import zenoh_config
    from telehaptic.netem.model import LinkParams
    from telehaptic.netem.relay import Relay

    rows = []
    for proto, via_relay, express in cases:
        kind = socket.SOCK_STREAM if proto == "tcp" else socket.SOCK_DGRAM
        sp, rp = free_port(kind), free_port(kind)
        delay = 0.2 if via_relay else 0.0
        relay = Relay(
            proto,
            ("127.0.0.1", rp),
            ("127.0.0.1", sp),
            {"m2s": LinkParams(delay_s=delay), "s2m": LinkParams(delay_s=delay)},
        ).start()
        sub_s = zenoh.open(zenoh_config([f"{proto}/127.0.0.1:{sp}"], []))
        pub_s = zenoh.open(zenoh_config([], [f"{proto}/127.0.0.1:{rp if via_relay else sp}"]))
        got: dict[int, int] = {}
        lock = threading.Lock()

        def on(sample, got=got, lock=lock):
            data = sample.payload.to_bytes()
            seq = int.from_bytes(data[:4], "big")
            with lock:
                got.setdefault(seq, time.monotonic_ns())

        sub = sub_s.declare_subscriber("bench/lat", on)
        pub = pub_s.declare_publisher(
            "bench/lat",
            congestion_control=zenoh.CongestionControl.DROP,
            priority=zenoh.Priority.REAL_TIME,
            express=express,
        )
        time.sleep(1.0)
        sent = {}
        for i in range(count):
            sent[i] = time.monotonic_ns()
            pub.put(i.to_bytes(4, "big") + bytes(26))
            time.sleep(period_s)
        time.sleep(0.6)
        lat = np.array([(got[i] - sent[i]) / 1e6 - delay * 1e3 for i in sent if i in got])
        st = relay.stats()["m2s"]
        own = f"{st['late_mean_s'] * 1e3:.3f} / {st['late_max_s'] * 1e3:.3f} ms" if via_relay else "—"
        rows.append(
            f"| {proto} | {'through the relay' if via_relay else 'direct'} | {'yes' if express else 'no'} "
            f"| {period_s * 1e3:.0f} ms | {delay * 1e3:.0f} ms | "
            f"{np.percentile(lat, 50):.3f} ms | {np.percentile(lat, 99):.3f} ms | {lat.max():.3f} ms | {own} | "
            f"{len(lat)}/{count} |"
        )
        del sub
        pub_s.close()
        sub_s.close()
        relay.close()
    return rows


def latency_table() -> str:
    """Every 20 ms direct and through the relay at 200 ms; every 200 ms (a heartbeat) express and batched."""
    often = tuple((p, r, True) for p in ("tcp", "udp") for r in (False, True))
    sparse = tuple((p, True, e) for p in ("tcp", "udp") for e in (True, False))
    head = [
        "| transport | path | express | messages every | configured delay | latency beyond it, p50 | p99 | max "
        "| relay's own lateness, mean / max | messages |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    rows = latency_rows(0.02, 500, often) + latency_rows(0.2, 100, sparse)
    return "Zenoh publisher → (relay) → subscriber, two Zenoh sessions on loopback, 30-byte messages:\n\n" + (
        "\n".join(head + rows) + "\n"
    )


def _run(*args: str) -> dict:
    with tempfile.TemporaryDirectory() as d:
        r = subprocess.run(
            [str(Path(sys.executable).with_name("telehaptic")), "run", "--runs-dir", d, *args],
            capture_output=True,
            text=True,
        )
        if r.returncode != 0:
            raise SystemExit(r.stderr)
        (run_dir,) = [p for p in Path(d).iterdir() if p.is_dir() and not p.is_symlink()]
        return json.loads((run_dir / "summary.json").read_text())


LOOP_S = 20.0


def standalone_loop(seconds: float = LOOP_S) -> dict:
    """The machine's floor: telehaptic's FixedRateLoop at 1 kHz with a step that does nothing, at
    the priority the roles' loops ask for."""
    from telehaptic.drivers.loop import LOOP_PRIORITY, FixedRateLoop

    loop = FixedRateLoop(1000.0, LOOP_PRIORITY)
    ticks = int(seconds * 1000)
    loop.run(lambda k: k + 1 < ticks)
    return loop.stats()


def _standalone() -> dict:
    cmd = [sys.executable, "-m", "bench.distributed", "standalone-loop"]
    done = subprocess.run(cmd, capture_output=True, text=True, cwd=ROOT, check=True)
    return json.loads(done.stdout)


def _loop_row(what: str, role: str, lp: dict, floor_p99_ms: float) -> str:
    pm = lp["period_ms"]
    return (
        f"| {what} | {role} | {lp.get('priority', 0)} | {pm['p50']:.3f} ms | {pm['p99']:.3f} ms | "
        f"×{pm['p99'] / floor_p99_ms:.2f} | {pm['max']:.3f} ms | "
        f"{lp['overruns']} ({100 * lp['overruns'] / lp['ticks']:.1f} %) | {lp['ticks']} |"
    )


def loop_table() -> str:
    """Twice each, interleaved: the standalone loop, a session with telemetry (the default:
    both roles record), one without (--no-recording)."""
    lines = [
        "| telemetry | loop | real-time priority | p50 | p99 | p99 against the standalone loop | max | late ticks "
        "| ticks |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    session = ["--map", "map1", "--rate-hz", "1000", "--set", "session.perception_divider=50"]
    session += ["--time-limit", f"{LOOP_S:g}", "--delay-ms", "200"]
    for _ in range(2):
        floor = _standalone()
        floor_p99 = floor["period_ms"]["p99"]
        lines.append(_loop_row("—", "standalone", floor, floor_p99))
        for telemetry in (True, False):
            s = _run(*session, *([] if telemetry else ["--no-recording"]))
            for role in ("slave", "master"):
                lines.append(_loop_row("on" if telemetry else "off", role, s["loops"][role], floor_p99))
    return (
        f"`telehaptic run --rate-hz 1000 --set session.perception_divider=50 --time-limit {LOOP_S:g}` (the wave "
        "loop at 1 kHz, perception at 20 Hz), with telemetry and with `--no-recording`, interleaved with a "
        "standalone loop that only sleeps to the next millisecond in a process of its own (the machine's floor), "
        "each loop at the real-time priority it got (SCHED_FIFO; 0: ordinary scheduling); a late tick starts more "
        "than half a period after its slot. With telemetry each role's recording is made by a writer process "
        "of its own:\n\n" + "\n".join(lines) + "\n"
    )


def main() -> int:
    what = sys.argv[1:] or ["latency", "loop"]
    if what == ["standalone-loop"]:  # a child of loop_table
        print(json.dumps(standalone_loop()))
        return 0
    for name in what:
        print({"latency": latency_table, "loop": loop_table}[name](), end="")
    return 0


if __name__ == "__main__":
    sys.exit(main())
