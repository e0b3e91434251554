"""Merging the three processes' reports into the run summary of CONTRACT.md."""

from __future__ import annotations

from typing import Any

import numpy as np

from telehaptic.common.config import Config

from .session import SessionOptions
from .summary import build_summary


def channel_energy_min(t_in: list[int], e_in: list[float], t_out: list[int], e_out: list[float]) -> float:
    """min over t of E(t) = E_in(t) - E_out(t) (eq. 3-18), 0 when it never went below."""
    _, energy = channel_energy_series(t_in, e_in, t_out, e_out)
    return float(min(0.0, energy.min())) if len(energy) else 0.0


def channel_energy_series(t_in: list[int], e_in: list[float], t_out: list[int],
                          e_out: list[float]) -> tuple[np.ndarray, np.ndarray]:
    """E(t) = E_in(t) - E_out(t) (eq. 3-18) on the union of both sides' times: each
    side's cumulative energy, sampled on its own clock, held between its samples."""
    if not t_in or not t_out:
        return np.zeros(0, dtype=np.int64), np.zeros(0)
    ti, ei = np.asarray(t_in), np.asarray(e_in)
    to, eo = np.asarray(t_out), np.asarray(e_out)
    times = np.union1d(ti, to)

    def held(t: np.ndarray, e: np.ndarray) -> np.ndarray:
        idx = np.searchsorted(t, times, side="right") - 1
        return np.where(idx >= 0, e[np.clip(idx, 0, None)], 0.0)
    return times, held(ti, ei) - held(to, eo)


def transparency_rmse(t_m: list[int], force_m: list[float], t_s: list[int], force_s: list[float],
                      delay_s: float) -> float:
    """RMS of F_m(t) - F_s(t - tau), F_s interpolated on the master's times."""
    if not t_m or not t_s:
        return 0.0
    tm = np.asarray(t_m, dtype=float)
    ts = np.asarray(t_s, dtype=float)
    fs = np.interp(tm - delay_s * 1e9, ts, np.asarray(force_s), left=0.0)
    return float(np.sqrt(np.mean((np.asarray(force_m) - fs) ** 2)))


def merge_reports(cfg: Config, opts: SessionOptions, slave: dict[str, Any],
                  master: dict[str, Any] | None, relay: dict[str, Any] | None) -> dict[str, Any]:
    master = master or {"tally": {"m2s_wave": [0, 0, 0], "m2s_cmd": [0, 0, 0]}, "rejected": {},
                        "series": {"t_ns": [], "fwd_in_j": [], "bwd_out_j": [], "force_m": []}, "loop": {}}
    s, m = slave["series"], master["series"]
    tallies = {**{k: tuple(v) for k, v in master["tally"].items()}, **{k: tuple(v) for k, v in slave["tally"].items()}}
    rejected = {**slave["rejected"], **master["rejected"]}
    time_s = slave["time_s"]
    outcome = slave["outcome"]
    extra: dict[str, Any] = {
        "loops": {"slave": slave["loop"], "master": master.get("loop", {})},
        "watchdog_stopped_s": round(slave["watchdog_stopped_s"], 3),
        "stops": {"count": slave["stops"]["count"], "longest_s": round(slave["stops"]["longest_s"], 3),
                  "at_s": slave["stops"]["at_s"]} if "stops" in slave else None,
        "end_reason": slave["reason"],
    }
    if "blind_s" in master:                      # the master held its commands for lack of feedback
        extra["master_blind_s"] = round(master["blind_s"], 3)
    if relay is not None:
        carried = {d: relay["directions"][d]["bytes_out"] for d in ("m2s", "s2m")}
        extra["wire"] = {"m2s_bytes": carried["m2s"], "s2m_bytes": carried["s2m"],
                         "m2s_bytes_per_s": round(carried["m2s"] / time_s, 3) if time_s else 0.0,
                         "s2m_bytes_per_s": round(carried["s2m"] / time_s, 3) if time_s else 0.0,
                         "m2s_packets": relay["directions"]["m2s"]["packets_out"],
                         "s2m_packets": relay["directions"]["s2m"]["packets_out"],
                         "relay_late_max_ms": round(1e3 * max(relay["directions"][d]["late_max_s"]
                                                               for d in ("m2s", "s2m")), 3)}
    return build_summary(
        cfg, opts, slave["map"], outcome if outcome != "aborted" else "aborted", time_s,
        slave["path_length_m"], slave["min_clearance_m"], tallies, rejected,
        channel_energy_min(m["t_ns"], m["fwd_in_j"], s["t_ns"], s["fwd_out_j"]),
        channel_energy_min(s["t_ns"], s["bwd_in_j"], m["t_ns"], m["bwd_out_j"]),
        transparency_rmse(m["t_ns"], m["force_m"], s["t_ns"], s["force_s"], cfg.link.delay_s),
        slave["collision"], stream_time_s={"m2s_wave": master.get("time_s", time_s),
                                           "m2s_cmd": master.get("time_s", time_s)}, **extra)
