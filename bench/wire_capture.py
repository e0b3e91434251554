"""What a distributed session puts on the wire, measured from outside (issue 14).

    .venv/bin/python bench/wire_capture.py [--runs N] [--quick] [--only TEXT] [--set KEY=VALUE ...]

Runs `telehaptic run` (slave, netem relay, master on loopback) under a packet
capture (`tcpdump -i lo`, needs root and tcpdump) and counts, per direction,
the L2 packets and bytes on the master's leg of the link (master <-> relay):
every frame as the capture saw it, Ethernet, IP and TCP/UDP headers, ACKs,
keep-alives and liveliness included. Beside them: the relay's own counters
(the summary's `wire`, TCP payload or UDP datagrams) and the wave streams'
message counts, so that samples, messages, packets and bytes can be compared.
Rates are per second of the session (`time_s`).
"""

from __future__ import annotations

import argparse
import json
import shutil
import struct
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
# (label, map, algorithm, rate_hz, deadband, transport); at 1 kHz the perception (sonar,
# force, guidance) runs at 20 Hz, every 50th wave tick, as in bench/distributed.py
PROFILES = (
    ("map1 PRF, 20 Hz", "map1", "prf", 20.0, "none", "tcp"),
    ("map1 PRF, 20 Hz", "map1", "prf", 20.0, "relative:0.2", "tcp"),
    ("map2 VFH+, 20 Hz", "map2", "vfh", 20.0, "none", "tcp"),
    ("map2 VFH+, 20 Hz", "map2", "vfh", 20.0, "relative:0.2", "tcp"),
    ("map2 VFH+, 20 Hz", "map2", "vfh", 20.0, "relative:0.2", "udp"),
    ("map1, 1 kHz wave loop", "map1", "prf", 1000.0, "none", "tcp"),
    ("map1, 1 kHz wave loop", "map1", "prf", 1000.0, "relative:0.2", "tcp"),
)


@dataclass
class Count:
    packets: int = 0
    l2_bytes: int = 0


def read_pcap(path: Path) -> list[tuple[int, int, int, int]]:
    """(original L2 length, IP protocol, source port, destination port) of each IPv4
    TCP/UDP frame of a pcap written by tcpdump on Linux's loopback (Ethernet frames)."""
    data = path.read_bytes()
    if len(data) < 24:
        return []
    magic = struct.unpack_from("<I", data)[0]
    endian = "<" if magic in (0xA1B2C3D4, 0xA1B23C4D) else ">"
    linktype = struct.unpack_from(endian + "I", data, 20)[0]
    l2_header = 14 if linktype == 1 else 16 if linktype == 113 else 0  # Ethernet | Linux cooked
    out, off = [], 24
    while off + 16 <= len(data):
        _, _, incl, orig = struct.unpack_from(endian + "IIII", data, off)
        frame = data[off + 16 : off + 16 + incl]
        off += 16 + incl
        ip = frame[l2_header:]
        if len(ip) < 20 or ip[0] >> 4 != 4:
            continue
        ihl, proto = (ip[0] & 0x0F) * 4, ip[9]
        if proto not in (6, 17) or len(ip) < ihl + 4:
            continue
        sport, dport = struct.unpack_from("!HH", ip, ihl)
        out.append((orig, proto, sport, dport))
    return out


def run_one(
    map_name: str, algorithm: str, rate_hz: float, deadband: str, transport: str, overrides: tuple[str, ...] = ()
) -> dict:
    with tempfile.TemporaryDirectory() as tmp:
        tmp_path = Path(tmp)
        pcap = tmp_path / "lo.pcap"
        cap = subprocess.Popen(
            ["tcpdump", "-i", "lo", "-n", "-s", "96", "-U", "-w", str(pcap), "tcp or udp"],
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
        )
        time.sleep(1.0)  # let the capture start
        summary_path = tmp_path / "summary.json"
        cmd = [
            str(ROOT / ".venv/bin/telehaptic"),
            "run",
            "--map",
            map_name,
            "--algorithm",
            algorithm,
            "--rate-hz",
            str(rate_hz),
            "--deadband",
            deadband,
            "--transport",
            transport,
            "--runs-dir",
            str(tmp_path / "runs"),
            "--no-recording",
            *(["--set", f"session.perception_divider={int(rate_hz // 20)}"] if rate_hz > 20 else []),
            *(arg for o in overrides for arg in ("--set", o)),
            "--json",
            str(summary_path),
        ]
        r = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
        time.sleep(0.5)
        cap.terminate()
        cap.wait(timeout=10)
        if r.returncode != 0:
            raise SystemExit(f"telehaptic run failed ({r.returncode}): {r.stderr.strip()[-300:]}")
        summary = json.loads(summary_path.read_text())
        ports = json.loads(next((tmp_path / "runs").glob("*/ports.json")).read_text())
        frames = read_pcap(pcap)
    relay = ports["relay"]
    ways = {"m2s": Count(), "s2m": Count()}
    for length, _proto, sport, dport in frames:
        way = "m2s" if dport == relay else "s2m" if sport == relay else None
        if way is not None:
            ways[way].packets += 1
            ways[way].l2_bytes += length
    t = summary["time_s"]
    st = summary["streams"]
    return {
        "time_s": t,
        "reached_goal": summary["reached_goal"],
        **{f"{w}_pkts_per_s": c.packets / t for w, c in ways.items()},
        **{f"{w}_l2_bytes_per_s": c.l2_bytes / t for w, c in ways.items()},
        **{f"{w}_relay_bytes_per_s": summary["wire"][f"{w}_bytes_per_s"] for w in ways},
        **{f"{w}_leg_pkts_per_s": summary["wire"][f"{w}_leg_packets_per_s"] for w in ways},
        **{f"{w}_leg_l2_bytes_per_s": summary["wire"][f"{w}_leg_l2_bytes_per_s"] for w in ways},
        "m2s_wave_msgs_per_s": st["m2s_wave"]["sent"] / t,
        "s2m_wave_msgs_per_s": st["s2m_wave"]["sent"] / t,
        "s2m_wave_reduction_pct": st["s2m_wave"]["reduction_pct"],
    }


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--runs", type=int, default=1, help="runs per profile (the table gives their mean)")
    ap.add_argument("--quick", action="store_true", help="the two map1 20 Hz TCP profiles only")
    ap.add_argument("--only", default="", help="the profiles whose label contains this text")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="a config override for every run")
    args = ap.parse_args()
    if shutil.which("tcpdump") is None:
        raise SystemExit("bench/wire_capture.py needs tcpdump (apt-get install tcpdump) and root")
    profiles = [p for p in (PROFILES[:2] if args.quick else PROFILES) if args.only in p[0]]
    print(
        "| session | deadband | transport | s2m wave reduction % | m2s pkts/s | m2s L2 B/s | s2m pkts/s "
        "| s2m L2 B/s | relay counters m2s / s2m B/s |"
    )
    print("|---|---|---|---|---|---|---|---|---|")
    for label, map_name, algorithm, rate, deadband, transport in profiles:
        rows = [run_one(map_name, algorithm, rate, deadband, transport, tuple(args.set)) for _ in range(args.runs)]

        def mean(key: str, rows: list[dict] = rows) -> float:
            return sum(r[key] for r in rows) / len(rows)

        print(
            f"| {label} | {deadband} | {transport} | {mean('s2m_wave_reduction_pct'):.1f} "
            f"| {mean('m2s_pkts_per_s'):.0f} | {mean('m2s_l2_bytes_per_s'):,.0f} "
            f"| {mean('s2m_pkts_per_s'):.0f} | {mean('s2m_l2_bytes_per_s'):,.0f} "
            f"| {mean('m2s_relay_bytes_per_s'):,.0f} / {mean('s2m_relay_bytes_per_s'):,.0f} |",
            flush=True,
        )
    sys.stdout.flush()


if __name__ == "__main__":
    main()
