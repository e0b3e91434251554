"""The run summary of docs/contract.md, built the same way for simulated and distributed
sessions: from the slave side's report (its node and its plant) and the master
node's report."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from telehaptic.common.config import Config
from telehaptic.common.metrics import FORCE_JND_N, reduction_pct, stream_figures
from telehaptic.common.outcome import COLLIDED, REACHED_GOAL, TIMED_OUT
from telehaptic.common.ports import STREAMS
from telehaptic.session import SessionOptions, summary_fields

if TYPE_CHECKING:  # types only: `telehaptic report` merges reports and simulates nothing
    from telehaptic.slave.node import SlaveNode
    from telehaptic.slave.plant import Plant


def slave_side(node: SlaveNode, plant: Plant, map_name: str, time_s: float) -> dict[str, Any]:
    """The robot side's report: its node's figures and how the run went."""
    return {
        "role": "slave",
        "map": map_name,
        "outcome": plant.outcome,
        "time_s": time_s,
        "path_length_m": plant.path_length_m,
        "min_clearance_m": plant.min_clearance_m,
        "collision": plant.collision,
        **node.report(),
    }


def _tally(t: list[int] | tuple[int, int, int]) -> tuple[int, int, int]:
    """(values offered, values sent, message bytes) of a report's tally."""
    samples, sent, message_bytes = t
    return int(samples), int(sent), int(message_bytes)


def felt_force(master: dict[str, Any]) -> dict[str, Any]:
    """Transparency: F_m(t) against the true F_s(t - tau), and the share of ticks the
    error stays within the force JND (Table 3-2)."""
    ticks = master.get("transparency_ticks", 0)
    within = master.get("within_jnd_ticks", 0)
    return {
        "rmse_n": round(master["transparency_rmse_n"], 6),
        "jnd_n": FORCE_JND_N,
        "within_jnd_pct": round(100.0 * within / ticks, 3) if ticks else 0.0,
    }


def feedback(slave: dict[str, Any], time_s: float) -> dict[str, Any]:
    """The deadband-coded feedback as the thesis counts it (Table 4-5): the force samples the
    band let through (deadband.signal "force") or the backward wave's (otherwise)."""
    fb = slave["feedback"]
    figures = stream_figures(fb["samples"], fb["sent"], 0, time_s, 0)
    return {
        "signal": fb["signal"],
        "samples": fb["samples"],
        "sent": fb["sent"],
        "reduction_pct": round(reduction_pct(fb["samples"], fb["sent"]), 3),
        "payload_bps": figures["payload_bps"],
    }


def frames(
    master: dict[str, Any], slave: dict[str, Any], stream_time_s: dict[str, float], time_s: float
) -> dict[str, Any]:
    """One frame per direction per tick: each direction's frames and bytes sent (and per
    second), and the frames its receiver refused."""
    out = {}
    for direction, sender, receiver, stream in (("m2s", master, slave, "m2s_wave"), ("s2m", slave, master, "s2m_wave")):
        # a killed role leaves no report: its figures are absent (test_run: the master killed)
        sent = sender.get("frames", {}).get("sent", {"frames": 0, "bytes": 0})
        t = stream_time_s.get(stream, time_s)
        per_s = 1.0 / t if t > 0 else 0.0
        out[direction] = {
            "frames": sent["frames"],
            "bytes": sent["bytes"],
            "frames_per_s": round(sent["frames"] * per_s, 3),
            "bytes_per_s": round(sent["bytes"] * per_s, 3),
            "rejected": receiver.get("frames", {}).get("rejected", 0),
        }
    return out


def build_summary(
    cfg: Config,
    opts: SessionOptions,
    slave: dict[str, Any],
    master: dict[str, Any],
    stream_time_s: dict[str, float] | None = None,
    **extra: Any,
) -> dict[str, Any]:
    """Rates are per second of `stream_time_s[stream]` (the sending process's own
    duration), else of the session's time."""
    stream_time_s = stream_time_s or {}
    time_s = slave["time_s"]
    tallies = {**master["tally"], **slave["tally"]}
    rejected = {**slave["rejected"], **master["rejected"]}
    outcome = slave["outcome"]
    summary = {
        **summary_fields(cfg, opts, slave["map"]),
        REACHED_GOAL: outcome == REACHED_GOAL,
        COLLIDED: outcome == COLLIDED,
        TIMED_OUT: outcome == TIMED_OUT,
        "time_s": round(time_s, 6),
        "path_length_m": round(slave["path_length_m"], 4),
        "min_clearance_m": round(slave["min_clearance_m"], 4),
        "streams": {
            name: stream_figures(*_tally(tallies[name]), stream_time_s.get(name, time_s), rejected.get(name, 0))
            for name in STREAMS
        },
        # eq. 3-18, each direction observed where it ends (common.reconstruction.ArrivalObserver)
        "energy": {
            "forward_min_j": round(slave["forward_min_j"], 9),
            "backward_min_j": round(master["backward_min_j"], 9),
        },
        "transparency_rmse_n": round(master["transparency_rmse_n"], 6),
        "felt_force": felt_force(master),
        "feedback": feedback(slave, stream_time_s.get("s2m_wave", time_s)),
        "collision": slave["collision"],
        "watchdog_stopped_s": round(slave["watchdog_stopped_s"], 3),
        "stops": {
            "count": slave["stops"]["count"],
            "longest_s": round(slave["stops"]["longest_s"], 3),
            "at_s": slave["stops"]["at_s"],
        },
        "master_blind_s": round(master["blind_s"], 3),
        **_link_health(slave, master),
        "frames": frames(master, slave, stream_time_s, time_s),
    }
    summary.update(extra)
    return summary


def _link_health(slave: dict[str, Any], master: dict[str, Any]) -> dict[str, Any]:
    """What each side saw of the link beyond its data: late, future and refused frames, the
    playout, the clocks, a full inbox, sessions opened again, passive ticks."""
    return {
        # frames that arrived later than the link's fastest by more than the watchdog: a
        # backlog after a stall, a link or relay that slowed down (common.watchdog.Lateness)
        "late": {"m2s": slave.get("late_frames", 0), "s2m": master.get("late_frames", 0)},
        # frames refused as stamped ahead of the present (forged, or a clock that stepped)
        "future": {"m2s": slave.get("future_frames", 0), "s2m": master.get("future_frames", 0)},
        # the wave's playout on a link that is not exact (common/playout.py): whether it was
        # used, its margin, samples late and bunched, ticks credited and forfeited
        "playout": {"m2s": slave.get("playout"), "s2m": master.get("playout")},
        # the peer's clock as each side measured it from the frames' echoes (distributed
        # sessions), and the frames the age bound and the handshake refused (common.inbox)
        "clock": {"m2s": slave.get("clock"), "s2m": master.get("clock")},
        # ticks whose drain found the Zenoh inbox full (telehaptic.link.transport.INBOX_FRAMES): a
        # flood, or a loop that stalled; what the ring dropped Zenoh does not count
        "inbox_full": {"m2s": slave.get("full_drains", 0), "s2m": master.get("full_drains", 0)},
        # times each role opened its Zenoh session again because the start was stuck
        # (telehaptic.link.transport.Link.unstick: a declaration lost on a reordering link)
        "reopened": {"slave": slave.get("reopened", 0), "master": master.get("reopened", 0)},
        "resubscribed": {"slave": slave.get("resubscribed", 0), "master": master.get("resubscribed", 0)},
        "redeclared": {"slave": slave.get("redeclared", 0), "master": master.get("redeclared", 0)},
        "passive_ticks": {"slave": slave["passive_ticks"], "master": master["passive_ticks"]},
    }


def summary_table(summary: dict[str, Any]) -> str:
    s = summary
    outcome = (
        "reached the goal"
        if s["reached_goal"]
        else "COLLIDED"
        if s["collided"]
        else "timed out"
        if s["timed_out"]
        else f"ABORTED ({s.get('end_reason', '?')})"
    )
    lines = [
        f"{s['map']} {s['algorithm']} seed {s['seed']}: {outcome} after {s['time_s']:.2f} s "
        f"(path {s['path_length_m']:.2f} m, min clearance {s['min_clearance_m']:.3f} m)",
        f"  delay {s['delay_ms']:g} ms, jitter {s['jitter_ms']:g} ms, loss {s['loss']:g}, "
        f"deadband {s['deadband']}, noise {s['noise_m']:g} m, {s['rate_hz']:g} Hz; "
        f"profile {s.get('profile', 'default')} (config {s.get('config_hash', '?')})",
        f"  {'stream':<10} {'samples':>8} {'sent':>8} {'reduction':>10} {'payload b/s':>12} "
        f"{'message b/s':>12} {'rejected':>8}",
    ]
    for name, st in s["streams"].items():
        lines.append(
            f"  {name:<10} {st['samples']:>8} {st['sent']:>8} {st['reduction_pct']:>9.1f}% "
            f"{st['payload_bps']:>12.1f} {st['message_bps']:>12.1f} {st['rejected']:>8}"
        )
    e = s["energy"]
    lines.append(
        f"  channel energy min: forward {e['forward_min_j']:.4f} J, backward {e['backward_min_j']:.4f} J; "
        f"transparency RMSE {s['transparency_rmse_n']:.4f} N"
    )
    if s.get("stops") and s["stops"]["count"]:
        st = s["stops"]
        lines.append(
            f"  robot stopped {st['count']} times by the watchdog (link or peer lost), "
            f"{s.get('watchdog_stopped_s', 0.0):.2f} s in all, longest {st['longest_s']:.2f} s"
        )
    if s.get("master_blind_s"):
        lines.append(f"  master without feedback (commands held) {s['master_blind_s']:.2f} s")
    if s.get("collision"):
        c = s["collision"]
        lines.append(f"  collision at {c['time_s']:.2f} s, ({c['x_m']:.2f}, {c['y_m']:.2f}), hit {c['hit']}")
    lines += _distributed_lines(s)
    return "\n".join(lines) + "\n"


def _distributed_lines(s: dict[str, Any]) -> list[str]:
    """A distributed session's wire (what the relay carried) and each role's loop period: the
    lines `run` and `report` print below the streams."""
    lines = []
    w = s.get("wire")
    if w:
        line = (
            f"  wire ({s.get('transport', '?')}, through the relay): m2s {w['m2s_bytes']} B "
            f"({w['m2s_bytes_per_s']:.0f} B/s), s2m {w['s2m_bytes']} B ({w['s2m_bytes_per_s']:.0f} B/s)"
        )
        if "m2s_leg_packets_per_s" in w:
            line += f"; packets/s on the master's leg m2s {w['m2s_leg_packets_per_s']:.1f}, "
            line += f"s2m {w['s2m_leg_packets_per_s']:.1f}"
        lines.append(line)
    for role in ("slave", "master"):
        lp = (s.get("loops") or {}).get(role) or {}
        if lp.get("period_ms"):
            lines.append(
                f"  {role} loop: p50 {lp['period_ms']['p50']:.3f} ms, p99 {lp['period_ms']['p99']:.3f} ms, "
                f"max {lp['period_ms']['max']:.3f} ms, {lp['overruns']} overruns"
            )
    return lines
