"""Figures of distributed sessions for BENCHMARKS.md (bench/regen.py makes them).

    .venv/bin/python -m bench.distributed [latency] [loop]

latency  one-way latency the pipeline adds on top of the configured delay (Zenoh publisher
         -> relay -> subscriber, two Zenoh sessions, messages of 30 bytes), p50/p99, TCP and
         UDP: 500 messages 20 ms apart, and 100 messages 200 ms apart (a coded stream's
         heartbeat), express and batched
loop     `telehaptic run --rate-hz 1000` for 20 s, twice with telemetry and twice without:
         both loops' period p50/p99/max and late ticks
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


def loop_table() -> str:
    """Twice each, with telemetry (the default: both roles record) and without (--no-recording)."""
    lines = [
        "| telemetry | role | target | p50 | p99 | max | late ticks | ticks |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for _ in range(2):
        for telemetry in (True, False):
            s = _run(
                "--map",
                "map1",
                "--rate-hz",
                "1000",
                "--set",
                "session.perception_divider=50",
                "--time-limit",
                "20",
                "--delay-ms",
                "200",
                *([] if telemetry else ["--no-recording"]),
            )
            for role in ("slave", "master"):
                lp = s["loops"][role]
                pm = lp["period_ms"]
                lines.append(
                    f"| {'on' if telemetry else 'off'} | {role} | 1.000 ms | {pm['p50']:.3f} ms | {pm['p99']:.3f} ms | "
                    f"{pm['max']:.3f} ms | {lp['overruns']} ({100 * lp['overruns'] / lp['ticks']:.1f} %) | "
                    f"{lp['ticks']} |"
                )
    return (
        "`telehaptic run --rate-hz 1000 --set session.perception_divider=50 --time-limit 20` (the wave loop at "
        "1 kHz, perception at 20 Hz), with telemetry and with `--no-recording`; a late tick starts more than half "
        "a period after its deadline:\n\n" + "\n".join(lines) + "\n"
    )


def main() -> int:
    what = sys.argv[1:] or ["latency", "loop"]
    for name in what:
        print({"latency": latency_table, "loop": loop_table}[name](), end="")
    return 0


if __name__ == "__main__":
    sys.exit(main())
