"""Figures of distributed sessions (issue 5), for BENCHMARKS.md.

    .venv/bin/python bench/distributed.py [latency] [loop] [wire] [sparse]

latency  one-way latency the pipeline adds on top of the relay's configured
         200 ms (Zenoh publisher -> relay -> subscriber, two Zenoh sessions,
         500 messages of 30 bytes at 50 Hz), p50/p99, tcp and udp
loop     `telehaptic run --rate-hz 1000` for 20 s: both loops' period p50/p99/max, overruns
sparse   the latency of messages 200 ms apart (a coded stream's heartbeat), express and
         batched, tcp and udp, through the relay
wire     `telehaptic run` at the thesis profile (20 Hz, 200 ms, map1, PRF) with no
         deadband, relative:0.2 and constant:0.1: bytes on the wire per second
         (relay counters: Zenoh framing, keep-alives and liveliness included)
         beside the wave streams' payload rates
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


def latency(period_s: float = 0.02, count: int = 500, cases: tuple = ()) -> None:
    """One-way latency beyond the configured delay; `cases`: (proto, via_relay, express)."""
    import zenoh

    from telehaptic.endpoints import free_port
    from telehaptic.netem.model import LinkParams
    from telehaptic.netem.relay import Relay
    from telehaptic.transport import zenoh_config

    print(
        "| transport | path | express | configured delay | latency beyond it, p50 | p99 | max "
        "| relay's own lateness, mean / max | messages |"
    )
    print("|---|---|---|---|---|---|---|---|---|")
    import socket

    cases = cases or tuple((p, r, True) for p, r in (("tcp", False), ("tcp", True), ("udp", False), ("udp", True)))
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
        print(
            f"| {proto} | {'through the relay' if via_relay else 'direct'} | {'yes' if express else 'no'} "
            f"| {delay * 1e3:.0f} ms | "
            f"{np.percentile(lat, 50):.3f} ms | {np.percentile(lat, 99):.3f} ms | {lat.max():.3f} ms | {own} | "
            f"{len(lat)}/{count} |",
            flush=True,
        )
        del sub
        pub_s.close()
        sub_s.close()
        relay.close()


def _run(*args: str) -> dict:
    with tempfile.TemporaryDirectory() as d:
        r = subprocess.run(
            [str(Path(sys.executable).with_name("telehaptic")), "run", "--runs-dir", d, *args],
            capture_output=True,
            text=True,
        )
        if r.returncode != 0:
            raise SystemExit(r.stderr)
        (run_dir,) = [p for p in Path(d).iterdir() if p.is_dir()]
        return json.loads((run_dir / "summary.json").read_text())


def loop() -> None:
    """Twice each, with telemetry (the default: both roles record) and without (--no-recording)."""
    print("| telemetry | role | target | p50 | p99 | max | late ticks | ticks |")
    print("|---|---|---|---|---|---|---|---|")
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
                print(
                    f"| {'on' if telemetry else 'off'} | {role} | 1.000 ms | {pm['p50']:.3f} ms | {pm['p99']:.3f} ms | "
                    f"{pm['max']:.3f} ms | {lp['overruns']} ({100 * lp['overruns'] / lp['ticks']:.1f} %) | "
                    f"{lp['ticks']} |",
                    flush=True,
                )


def wire() -> None:
    print(
        "| deadband | transport | m2s wire B/s | s2m wire B/s | m2s_wave + m2s_cmd payload B/s "
        "| s2m_wave + s2m_guide payload B/s | overhead m2s | overhead s2m | m2s_wave / s2m_wave reduction |"
    )
    print("|---|---|---|---|---|---|---|---|---|")
    for deadband in ("none", "relative:0.2", "constant:0.1"):
        for proto in ("tcp", "udp"):
            s = _run("--map", "map1", "--delay-ms", "200", "--deadband", deadband, "--transport", proto)
            st, w = s["streams"], s["wire"]
            pay_m = (st["m2s_wave"]["payload_bps"] + st["m2s_cmd"]["payload_bps"]) / 8
            pay_s = (st["s2m_wave"]["payload_bps"] + st["s2m_guide"]["payload_bps"]) / 8
            print(
                f"| {deadband} | {proto} | {w['m2s_bytes_per_s']:.0f} | {w['s2m_bytes_per_s']:.0f} | {pay_m:.0f} | "
                f"{pay_s:.0f} | {w['m2s_bytes_per_s'] / pay_m:.1f}x | {w['s2m_bytes_per_s'] / pay_s:.1f}x | "
                f"{st['m2s_wave']['reduction_pct']:.1f} / {st['s2m_wave']['reduction_pct']:.1f} % |",
                flush=True,
            )


def sparse() -> None:
    """Coded streams are sparse (a heartbeat every 0.2 s): the latency of messages 200 ms
    apart (upstream eclipse-zenoh/zenoh#1674 reports a penalty there), express or batched."""
    latency(0.2, 100, tuple((p, True, e) for p in ("tcp", "udp") for e in (True, False)))


def main() -> int:
    what = sys.argv[1:] or ["latency", "loop", "wire"]
    for name in what:
        print(f"\n### {name}\n")
        {"latency": latency, "loop": loop, "wire": wire, "sparse": sparse}[name]()
    return 0


if __name__ == "__main__":
    sys.exit(main())
