"""What a distributed session puts on the wire, measured from outside (issue 14).

    .venv/bin/python bench/wire_capture.py [--runs N] [--quick] [--only TEXT] [--set KEY=VALUE ...]
    .venv/bin/python bench/wire_capture.py --grid [--runs N] [--only TEXT] [--set KEY=VALUE ...]

`--grid` is issue 14's acceptance grid: maps 2 and 3, PRF and VFH+, TCP and UDP,
at 20 Hz, each without a deadband and with relative 0.2 and config/sparse.toml
(the command and guidance coded), then map 1 at 1 kHz; one row per profile with
the wave-sample, message (frame), wire-packet and wire-byte reductions against
the same profile without a deadband and against issue 14's uncompressed session
(map 2, VFH+, TCP: 62 / 46 packets/s and 6,130 / 5,800 L2 B/s, m2s / s2m; at
1 kHz map 1: 1,124 / 1,102 and 131,900 / 129,800).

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
    map_name: str,
    algorithm: str,
    rate_hz: float,
    deadband: str,
    transport: str,
    overrides: tuple[str, ...] = (),
    configs: tuple[str, ...] = (),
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
            *(arg for c in configs for arg in ("--config", str(ROOT / c))),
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
    plays = list(summary["playout"].values())
    return {
        "time_s": t,
        "reached_goal": summary["reached_goal"],
        **{f"{w}_pkts_per_s": c.packets / t for w, c in ways.items()},
        **{f"{w}_l2_bytes_per_s": c.l2_bytes / t for w, c in ways.items()},
        **{f"{w}_relay_bytes_per_s": summary["wire"][f"{w}_bytes_per_s"] for w in ways},
        **{f"{w}_leg_pkts_per_s": summary["wire"][f"{w}_leg_packets_per_s"] for w in ways},
        **{f"{w}_leg_l2_bytes_per_s": summary["wire"][f"{w}_leg_l2_bytes_per_s"] for w in ways},
        **{f"{w}_frames_per_s": summary["frames"][w]["frames_per_s"] for w in ways},
        **{f"{w}_wave_reduction_pct": st[f"{w}_wave"]["reduction_pct"] for w in ways},
        "m2s_wave_msgs_per_s": st["m2s_wave"]["sent"] / t,
        "s2m_wave_msgs_per_s": st["s2m_wave"]["sent"] / t,
        "s2m_wave_reduction_pct": st["s2m_wave"]["reduction_pct"],
        "felt_rmse_n": summary["transparency_rmse_n"],
        # samples the wave's playout saw late, both ways (-1: no playout on this link)
        "playout_late": sum(p["late"] for p in plays) if all(p["used"] for p in plays) else -1,
    }


# issue 14's uncompressed session (map2 VFH+, 20 Hz, TCP, before frames): packets/s, L2 B/s
ISSUE_BASELINE = {"m2s": (62.0, 6130.0), "s2m": (46.0, 5800.0)}
ISSUE_BASELINE_1KHZ = {"m2s": (1124.0, 131900.0), "s2m": (1102.0, 129800.0)}  # map1, 1 kHz, TCP
GRID = [(m, a, 20.0, t) for m in ("map2", "map3") for a in ("prf", "vfh") for t in ("tcp", "udp")]
GRID += [("map1", "prf", 1000.0, t) for t in ("tcp", "udp")]


def _cut(after: float, before: float) -> str:
    return f"{100.0 * (1.0 - after / before):.0f}" if before else "-"


def grid(runs: int, only: str = "", sets: tuple[str, ...] = ()) -> None:
    """One row per profile and direction: none vs relative 0.2 + config/sparse.toml; `only`:
    the profiles whose label and transport ("map2 VFH+, 20 Hz tcp") contain it."""
    print(
        "| session | transport | dir | wave samples cut % | frames/s none → coded (cut %) "
        "| packets/s none → coded (cut %; vs issue %) | L2 B/s none → coded (cut %; vs issue %) "
        "| felt RMSE coded N | playout late |"
    )
    print("|---|---|---|---|---|---|---|---|---|")
    for map_name, algorithm, rate, transport in GRID:
        label = f"{map_name} {'PRF' if algorithm == 'prf' else 'VFH+'}, {rate:g} Hz"
        if only not in f"{label} {transport}":
            continue
        res = {}
        for deadband, configs in (("none", ()), ("relative:0.2", ("config/sparse.toml",))):
            rows = [run_one(map_name, algorithm, rate, deadband, transport, sets, configs) for _ in range(runs)]
            res[deadband] = {k: sum(r[k] for r in rows) / len(rows) for k in rows[0] if k != "reached_goal"}
        none, coded = res["none"], res["relative:0.2"]
        for w in ("m2s", "s2m"):
            base_pkts, base_bytes = (ISSUE_BASELINE_1KHZ if rate > 20 else ISSUE_BASELINE)[w]
            f0, f1 = none[f"{w}_frames_per_s"], coded[f"{w}_frames_per_s"]
            p0, p1 = none[f"{w}_pkts_per_s"], coded[f"{w}_pkts_per_s"]
            b0, b1 = none[f"{w}_l2_bytes_per_s"], coded[f"{w}_l2_bytes_per_s"]
            vs, vsb = f"; {_cut(p1, base_pkts)}", f"; {_cut(b1, base_bytes)}"
            print(
                f"| {label} | {transport} | {w} | {coded[f'{w}_wave_reduction_pct']:.1f} "
                f"| {f0:.1f} → {f1:.1f} ({_cut(f1, f0)}) | {p0:.1f} → {p1:.1f} ({_cut(p1, p0)}{vs}) "
                f"| {b0:,.0f} → {b1:,.0f} ({_cut(b1, b0)}{vsb}) "
                f"| {coded['felt_rmse_n']:.2f} | {coded['playout_late']:.0f} |",
                flush=True,
            )


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--runs", type=int, default=1, help="runs per profile (the table gives their mean)")
    ap.add_argument("--quick", action="store_true", help="the two map1 20 Hz TCP profiles only")
    ap.add_argument("--only", default="", help="the profiles whose label contains this text")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="a config override for every run")
    ap.add_argument("--grid", action="store_true", help="issue 14's acceptance grid (module docstring)")
    args = ap.parse_args()
    if shutil.which("tcpdump") is None:
        raise SystemExit("bench/wire_capture.py needs tcpdump (apt-get install tcpdump) and root")
    if args.grid:
        grid(args.runs, args.only, tuple(args.set))
        return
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
