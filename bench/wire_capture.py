"""What a distributed session puts on the wire, measured from outside.

    .venv/bin/python -m bench.wire_capture [--profile NAME] [--set KEY=VALUE ...]

Runs `telehaptic run` (slave, netem relay, master on loopback) on map 2 with VFH+ and map 3
with PRF, 200 ms one way, over TCP and UDP, without a deadband and with relative 0.2, under a
packet capture (`tcpdump -i lo`, where tcpdump and root are there) and counts, per
direction, the L2 packets and bytes on the master's leg of the link (master <-> relay): every
frame as the capture saw it, Ethernet, IP and TCP/UDP headers, ACKs, Zenoh keep-alives and
liveliness included. Beside them the summary's own count of the same leg (`wire.D_leg_*`:
the kernel's TCP segment counters, or the relay's datagrams) and the floor a sparse wire
cannot go below while the peer's watchdog needs a heartbeat: 1/`transport.heartbeat_s`
frames a second each way over UDP, twice that over TCP (each frame's ACK comes back the
other way). Rates are per second of the session (`time_s`).
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import struct
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parent.parent
SESSIONS = (("map2", "vfh"), ("map3", "prf"))
BANDS = ("none", "relative:0.2")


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


def can_capture() -> bool:
    return shutil.which("tcpdump") is not None and os.geteuid() == 0


def run_one(map_name: str, algorithm: str, deadband: str, transport: str, extra: tuple[str, ...] = ()) -> dict:
    """One `telehaptic run` under the capture: per direction, the capture's packets and L2
    bytes a second on the master's leg (None without tcpdump) and the summary's."""
    with tempfile.TemporaryDirectory() as tmp:
        tmp_path = Path(tmp)
        pcap = tmp_path / "lo.pcap"
        cap = None
        if can_capture():
            cap = subprocess.Popen(
                ["tcpdump", "-i", "lo", "-n", "-s", "96", "-U", "-w", str(pcap), "tcp or udp"],
                stdout=subprocess.DEVNULL,
                stderr=subprocess.DEVNULL,
            )
            time.sleep(1.0)  # let the capture start
        summary_path = tmp_path / "summary.json"
        cmd = [sys.executable, "-m", "telehaptic", "run", "--map", map_name, "--algorithm", algorithm]
        cmd += ["--delay-ms", "200", "--deadband", deadband, "--transport", transport, "--no-recording"]
        cmd += ["--runs-dir", str(tmp_path / "runs"), "--json", str(summary_path), *extra]
        r = subprocess.run(cmd, capture_output=True, text=True, timeout=400)
        if cap is not None:
            time.sleep(0.5)
            cap.terminate()
            cap.wait(timeout=10)
        if r.returncode != 0:
            raise SystemExit(f"telehaptic run failed ({r.returncode}): {r.stderr.strip()[-300:]}")
        summary = json.loads(summary_path.read_text())
        relay = json.loads(next((tmp_path / "runs").glob("2*/ports.json")).read_text())["relay"]
        frames = read_pcap(pcap) if cap is not None else None
    t = summary["time_s"]
    out: dict[str, Any] = {"time_s": t, "reached_goal": summary["reached_goal"], "profile": summary["profile"]}
    out["link_protocol"] = summary["link_protocol"]
    for way in ("m2s", "s2m"):
        if frames is not None:
            mine = [n for n, _, sport, dport in frames if (dport if way == "m2s" else sport) == relay]
            out[f"{way}_capture_pps"], out[f"{way}_capture_l2_bps"] = len(mine) / t, sum(mine) / t
        out[f"{way}_leg_pps"] = summary["wire"][f"{way}_leg_packets_per_s"]
        out[f"{way}_leg_l2_bps"] = summary["wire"][f"{way}_leg_l2_bytes_per_s"]
    return out


def floor_pps(link_protocol: str, heartbeat_s: float) -> float:
    """The fewest packets a second each way a coded session sends while both watchdogs are
    fed: one heartbeat, and over a transport with acknowledgements (TCP, TLS, QUIC) the ACK
    of the peer's."""
    return (1.0 if link_protocol == "udp" else 2.0) / heartbeat_s


def wire_table(profile: str = "default", overrides: tuple[str, ...] = ()) -> str:
    """The rows, and what README's headline keeps of them (build/figures/wire.json)."""
    from bench.grid import keep
    from telehaptic.configfile import load_config

    heartbeat_s = load_config(overrides=overrides, profile=profile).transport.heartbeat_s
    extra = ("--profile", profile, *(x for o in overrides for x in ("--set", o)))
    counted = "capture" if can_capture() else "leg"  # without tcpdump: the summary's own count
    lines = [
        "| session | transport | deadband | packets/s m2s / s2m | × floor | summary's count m2s / s2m "
        "| L2 B/s m2s / s2m | cut against no deadband, packets / bytes |",
        "|---|---|---|---|---|---|---|---|",
    ]
    kept = []
    for map_name, algorithm in SESSIONS:
        for transport in ("tcp", "udp"):
            runs = {band: run_one(map_name, algorithm, band, transport, extra) for band in BANDS}
            spoken = runs["none"]["link_protocol"]
            floor = floor_pps(spoken, heartbeat_s)
            for band, r in runs.items():
                pps = [r[f"{w}_{counted}_pps"] for w in ("m2s", "s2m")]
                l2 = [r[f"{w}_{counted}_l2_bps"] for w in ("m2s", "s2m")]
                base = runs["none"]
                p0 = sum(base[f"{w}_{counted}_pps"] for w in ("m2s", "s2m"))
                b0 = sum(base[f"{w}_{counted}_l2_bps"] for w in ("m2s", "s2m"))
                cut = f"{100 * (1 - sum(pps) / p0):.0f} % / {100 * (1 - sum(l2) / b0):.0f} %" if band != "none" else "—"
                lines.append(
                    f"| {map_name} {algorithm} | {transport} ({spoken}) | {band} | {pps[0]:.1f} / {pps[1]:.1f} "
                    f"| ×{pps[0] / floor:.2f} / ×{pps[1] / floor:.2f} "
                    f"| {r['m2s_leg_pps']:.1f} / {r['s2m_leg_pps']:.1f} | {l2[0]:,.0f} / {l2[1]:,.0f} | {cut} |"
                )
                if band != "none":
                    kept.append(
                        {
                            "map": map_name,
                            "algorithm": algorithm,
                            "transport": transport,
                            "spoken": spoken,
                            "deadband": band,
                            "m2s_pps": pps[0],
                            "s2m_pps": pps[1],
                            "m2s_floor_x": pps[0] / floor,
                            "s2m_floor_x": pps[1] / floor,
                            "none_pps": sum(base[f"{w}_{counted}_pps"] for w in ("m2s", "s2m")) / 2,
                        }
                    )
    keep("wire", kept)
    how = "a capture, `tcpdump -i lo`" if counted == "capture" else "the summary's `wire.D_leg_*` (no tcpdump here)"
    return (
        "`telehaptic run --delay-ms 200 --transport T --deadband D`, the master's leg (master ↔ relay) counted by "
        f"{how}; the roles paired (the default: TLS over TCP, QUIC over UDP). The floor is 2/`transport.heartbeat_s` "
        f"= {2 / heartbeat_s:g} packets/s each way over TLS and QUIC (a heartbeat and the ACK of the peer's), "
        f"1/`transport.heartbeat_s` = {1 / heartbeat_s:g} over plain UDP:\n\n" + "\n".join(lines) + "\n"
    )


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--profile", default="default", help="the profile of every run")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="a config override for every run")
    args = ap.parse_args()
    print(wire_table(args.profile, tuple(args.set)), end="")


if __name__ == "__main__":
    main()
