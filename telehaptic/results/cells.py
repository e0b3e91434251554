"""The experiment report's cells: the runs of one grid cell (set, map, algorithm, deadband,
noise, link) aggregated into the figures of the thesis's tables.

What sigma and Var are computed over (the thesis leaves it open): the
standard deviation (ddof = 1) and variance, over the runs of one cell, of the
per-run bandwidth of the deadband-coded feedback (the summary's `feedback`:
the backward wave `s2m_wave`, or the force samples when the band codes F_s,
deadband.signal = "force") in b/s, 32 bits per transmitted value (section 4-2).
"""

from __future__ import annotations

import math
import statistics
from collections.abc import Iterable
from dataclasses import dataclass
from typing import Any

from telehaptic.results.intervals import mean_half_width, wilson_pct

STREAM = "s2m_wave"


@dataclass(frozen=True)
class Cell:
    """Aggregates over the runs of one grid cell."""

    n: int
    bandwidth: float
    sigma: float
    var: float
    time: float | None  # mean time of the runs that reached the goal
    reduction: float
    collisions: float  # % of runs that ended in a collision
    goals: float  # % of runs that reached the goal
    felt_rmse: float = 0.0  # mean over runs of the RMS of F_m(t) - F_s(t - tau), N
    within_jnd: float = 0.0  # mean share of ticks with that error within the force JND, %
    passive: float = 100.0  # % of runs whose two channels stayed passive (eq. 3-18, both minima >= 0)
    goals_ci: tuple[float, float] = (0.0, 100.0)  # 95 % interval of `goals` (telehaptic.results.intervals)
    collisions_ci: tuple[float, float] = (0.0, 100.0)  # and of `collisions`
    time_half: float | None = None  # half the 95 % interval of `time` (None: fewer than two goals)


def feedback_of(s: dict[str, Any]) -> dict[str, Any]:
    """The deadband-coded feedback of one summary (older summaries: the backward wave)."""
    return s.get("feedback") or s["streams"][STREAM]


def cell_key(s: dict[str, Any]) -> tuple:
    return (
        s["set"],
        s["map"],
        s["algorithm"],
        s["deadband"],
        float(s["noise_m"]),
        float(s["delay_ms"]),
        float(s["jitter_ms"]),
        float(s["loss"]),
        float(s["rate_hz"]),
    )


def aggregate(summaries: Iterable[dict[str, Any]]) -> dict[tuple, Cell]:
    groups: dict[tuple, list[dict[str, Any]]] = {}
    for s in summaries:
        groups.setdefault(cell_key(s), []).append(s)
    cells = {}
    for key, runs in groups.items():
        bw = [feedback_of(r)["payload_bps"] for r in runs]
        times = [r["time_s"] for r in runs if r["reached_goal"]]
        sigma = statistics.stdev(bw) if len(bw) > 1 else 0.0
        goals, collisions = sum(r["reached_goal"] for r in runs), sum(r["collided"] for r in runs)
        cells[key] = Cell(
            n=len(runs),
            bandwidth=statistics.mean(bw),
            sigma=sigma,
            var=sigma**2,
            time=statistics.mean(times) if times else None,
            reduction=statistics.mean(feedback_of(r)["reduction_pct"] for r in runs),
            collisions=100.0 * collisions / len(runs),
            goals=100.0 * goals / len(runs),
            felt_rmse=statistics.mean(r["transparency_rmse_n"] for r in runs),
            within_jnd=statistics.mean(r.get("felt_force", {}).get("within_jnd_pct", 0.0) for r in runs),
            passive=100.0 * sum(_passive(r) for r in runs) / len(runs),
            goals_ci=wilson_pct(goals, len(runs)),
            collisions_ci=wilson_pct(collisions, len(runs)),
            time_half=mean_half_width(times),
        )
    return cells


def _passive(s: dict[str, Any]) -> bool:
    return s["energy"]["forward_min_j"] >= 0.0 and s["energy"]["backward_min_j"] >= 0.0


def find(
    cells: dict[tuple, Cell],
    set_name: str,
    map_name: str,
    algorithm: str,
    deadband: str | None = None,
    noise: float | None = None,
) -> Cell | None:
    """The cell of a thesis table (first match on the given fields)."""
    for key, cell in sorted(cells.items()):
        if (
            key[0] == set_name
            and key[1] == map_name
            and key[2] == algorithm
            and (deadband is None or key[3] == deadband)
            and (noise is None or math.isclose(key[4], noise))
        ):
            return cell
    return None
