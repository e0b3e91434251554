"""Merging the three processes' reports into the run summary of docs/contract.md.

Every figure is the nodes' own (streams, watchdogs, the passivity observers,
the felt-force error), the same as in a simulated session; the relay adds
what it carried (`wire`)."""

from __future__ import annotations

from typing import Any

from telehaptic.common.config import Config
from telehaptic.results.summary import build_summary
from telehaptic.session import SessionOptions

NO_RECORDING = {"recorded": False, "dropped": 0, "live_dropped": 0}  # a role that recorded nothing
NO_MASTER = {
    "tally": {"m2s_wave": [0, 0, 0], "m2s_cmd": [0, 0, 0]},
    "rejected": {},
    "blind_s": 0.0,
    "backward_min_j": 0.0,
    "transparency_rmse_n": 0.0,
    "passive_ticks": 0,
    "loop": {},
}


def merge_reports(
    cfg: Config,
    opts: SessionOptions,
    slave: dict[str, Any],
    master: dict[str, Any] | None,
    relay: dict[str, Any] | None,
) -> dict[str, Any]:
    master = master or {**NO_MASTER, "time_s": slave["time_s"]}
    time_s = slave["time_s"]
    extra: dict[str, Any] = {
        "loops": {"slave": slave["loop"], "master": master.get("loop", {})},
        "telemetry": {r: report.get("telemetry", NO_RECORDING) for r, report in (("slave", slave), ("master", master))},
        "end_reason": slave["reason"],
    }
    record = slave.get("session") or {}
    if "security" in record:  # how the link was secured, and the protocol the roles spoke
        extra["security"], extra["link_protocol"] = record["security"], record["link_protocol"]
    if relay is not None:
        carried = {d: relay["directions"][d]["bytes_out"] for d in ("m2s", "s2m")}
        extra["wire"] = {
            "m2s_bytes": carried["m2s"],
            "s2m_bytes": carried["s2m"],
            "m2s_bytes_per_s": round(carried["m2s"] / time_s, 3) if time_s else 0.0,
            "s2m_bytes_per_s": round(carried["s2m"] / time_s, 3) if time_s else 0.0,
            "m2s_packets": relay["directions"]["m2s"]["packets_out"],
            "s2m_packets": relay["directions"]["s2m"]["packets_out"],
            "relay_late_max_ms": round(1e3 * max(relay["directions"][d]["late_max_s"] for d in ("m2s", "s2m")), 3),
        }
        leg = relay.get("leg")
        if leg is not None:  # the master's leg as a capture counts it: packets, L2 bytes
            for d in ("m2s", "s2m"):
                for what in ("packets", "l2_bytes"):
                    n = leg[f"{d}_{what}"]
                    extra["wire"][f"{d}_leg_{what}"] = n
                    extra["wire"][f"{d}_leg_{what}_per_s"] = round(n / time_s, 3) if time_s else 0.0
            extra["wire"]["leg_counted"] = leg["counted"]
    return build_summary(
        cfg, opts, slave, master, stream_time_s={"m2s_wave": master["time_s"], "m2s_cmd": master["time_s"]}, **extra
    )
