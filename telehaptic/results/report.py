"""The experiment report: results.json, results.csv, tables.md (ours beside the
thesis's, Tables 5-1 ... 5-16) and a generated summary of where they agree (the cells'
figures: telehaptic.results.cells)."""

from __future__ import annotations

import csv
import io
import json
import math
import statistics
from pathlib import Path
from typing import Any

from telehaptic.configfile import data_path, read_toml
from telehaptic.files import write_atomically
from telehaptic.results.cells import Cell, aggregate, find

ALGORITHMS = (("prf", "PRF"), ("vfh", "VFH+"))
NOISE_LEVELS = (0.01, 0.05, 0.1, 0.25, 0.5)


def fmt(x: float | None, digits: int = 2) -> str:
    return "—" if x is None else f"{x:.{digits}f}"


def rate_ci(pct: float, ci: tuple[float, float]) -> str:
    """A rate in % with its 95 % interval: `40 (31–50)`."""
    return f"{pct:.0f} ({ci[0]:.0f}–{ci[1]:.0f})"


def mean_ci(mean: float | None, half: float | None, digits: int = 2) -> str:
    """A mean with half its 95 % interval: `23.15 ± 0.12` (none without two values)."""
    return fmt(mean, digits) + ("" if half is None else f" ± {half:.{digits}f}")


def _pair(ours: float | None, theirs: float | None, digits: int = 2) -> str:
    return f"{fmt(ours, digits)} / {'—' if theirs is None else f'{theirs:g}'}"


ROWS = (
    ("Bandwidth (b/s)", "bandwidth", 1),
    ("σ (b/s)", "sigma", 2),
    ("Var (b²/s²)", "var", 2),
    ("Time (s)", "time", 2),
    ("Reduction (%)", "reduction", 1),
    ("Collisions (%)", "collisions", 0),
)


def thesis_tables(cells: dict[tuple, Cell], thesis: dict[str, Any], titles: dict[str, str]) -> list[str]:
    out: list[str] = []
    for t in thesis["tables"]:
        deadband = t.get("deadband")
        found = {alg: find(cells, t["set"], t["map"], alg, deadband) for alg, _ in ALGORITHMS}
        if not any(found.values()):
            continue
        n = max(c.n for c in found.values() if c)
        head = f"### Table {t['table']} — {t['map']}, {t['set']}: {titles.get(t['set'], '')}"
        if deadband:
            head += f" — deadband {deadband}"
        out += [head, "", f"ours / thesis; {n} runs per column", "", "| Variable | PRF | VFH+ |", "|---|---|---|"]
        for label, attr, digits in ROWS:
            cols = []
            for alg, _ in ALGORITHMS:
                c = found[alg]
                cols.append(_pair(getattr(c, attr) if c else None, t[alg].get(attr), digits))
            out.append(f"| {label} | {cols[0]} | {cols[1]} |")
        out.append("")
    for t in thesis["noise_tables"]:
        rows = []
        for noise, theirs in zip(t["noise_m"], t["rows"], strict=True):
            rel = find(cells, "set4", t["map"], t["algorithm"], "relative:0.2", noise)
            con = find(cells, "set4", t["map"], t["algorithm"], "constant:0.1", noise)
            if rel is None and con is None:
                continue
            rows.append(
                f"| {noise:g} m | {_pair(rel.collisions if rel else None, theirs[0], 0)} "
                f"| {_pair(rel.reduction if rel else None, theirs[1], 1)} "
                f"| {_pair(con.collisions if con else None, theirs[2], 0)} "
                f"| {_pair(con.reduction if con else None, theirs[3], 1)} |"
            )
        if rows:
            name = dict(ALGORITHMS)[t["algorithm"]]
            out += [
                f"### Table {t['table']} — {t['map']} with {name}, set4: sonar noise",
                "",
                "ours / thesis; C = collisions %, R = reduction %, R = relative:0.2, C = constant:0.1",
                "",
                "| Uncertainty | C_R | R_R | C_C | R_C |",
                "|---|---|---|---|---|",
                *rows,
                "",
            ]
    return out


def _span(values: list[float]) -> str:
    values = [v for v in values if v is not None]
    if not values:
        return "—"
    lo, hi = min(values), max(values)
    return f"{lo:.1f}" if math.isclose(lo, hi, abs_tol=0.05) else f"{lo:.1f}–{hi:.1f}"


def _verdict(ours: list[float], theirs: list[float], tolerance: float) -> str:
    ours = [v for v in ours if v is not None]
    if not ours or not theirs:
        return "no data"
    lo, hi = min(theirs) - tolerance, max(theirs) + tolerance
    inside = sum(lo <= v <= hi for v in ours)
    if inside == len(ours):
        return "agrees"
    return "differs" if inside == 0 else "partly agrees"


def summary_lines(cells: dict[tuple, Cell], thesis: dict[str, Any]) -> list[str]:
    """Where we agree with the thesis and where we differ, one line per comparison."""
    lines = []
    checks = [  # (label, attr, set, deadband, tolerance)
        ("bandwidth without compression (b/s)", "bandwidth", ("set1", "set2"), None, 15.0),
        ("time to goal without compression (s)", "time", ("set1", "set2"), None, 3.0),
        ("time to goal with relative:0.2 (s)", "time", ("set3",), "relative:0.2", 3.0),
        ("reduction with relative:0.2 (%)", "reduction", ("set3",), "relative:0.2", 2.0),
        ("reduction with constant:0.1 (%)", "reduction", ("set3",), "constant:0.1", 2.0),
        ("collisions, sets 1-3 (%)", "collisions", ("set1", "set2", "set3"), None, 0.0),
    ]
    for label, attr, sets, deadband, tol in checks:
        for alg, name in ALGORITHMS:
            ours, theirs = [], []
            for t in thesis["tables"]:
                if t["set"] in sets and (deadband is None or t.get("deadband") == deadband) and attr in t[alg]:
                    c = find(cells, t["set"], t["map"], alg, t.get("deadband"))
                    if c is not None:
                        ours.append(getattr(c, attr))
                        theirs.append(t[alg][attr])
            if ours:
                lines.append(
                    f"- {name} {label}: ours {_span(ours)} vs thesis {_span(theirs)} — {_verdict(ours, theirs, tol)}."
                )
    for alg, name in ALGORITHMS:
        ours_c, theirs_c, ours_r, theirs_r, ours_g = [], [], [], [], []
        for t in thesis["noise_tables"]:
            if t["algorithm"] != alg:
                continue
            for noise, row in zip(t["noise_m"], t["rows"], strict=True):
                for deadband, ci, ri in (("relative:0.2", 0, 1), ("constant:0.1", 2, 3)):
                    c = find(cells, "set4", t["map"], alg, deadband, noise)
                    if c is not None:
                        ours_c.append((noise, c.collisions))
                        theirs_c.append((noise, row[ci]))
                        ours_g.append((noise, c.goals))
                        ours_r.append(c.reduction)
                        theirs_r.append(row[ri])
        if ours_c:

            def rate(pairs, low):
                vals = [v for n, v in pairs if (n <= 0.1) == low]
                return statistics.mean(vals) if vals else None

            lines.append(
                f"- {name} under sonar noise: collision rate ≤ 0.1 m ours {fmt(rate(ours_c, True), 0)} % vs thesis "
                f"{fmt(rate(theirs_c, True), 0)} %; ≥ 0.25 m ours {fmt(rate(ours_c, False), 0)} % vs thesis "
                f"{fmt(rate(theirs_c, False), 0)} %; reduction ours {_span(ours_r)} % vs thesis {_span(theirs_r)} %; "
                f"ours reached the goal in {fmt(rate(ours_g, True), 0)} % of the runs at ≤ 0.1 m and "
                f"{fmt(rate(ours_g, False), 0)} % at ≥ 0.25 m (the rest timed out)."
            )
    return lines


def _mean(values: list[float]) -> float | None:
    return statistics.mean(values) if values else None


def by_set_lines(cells: dict[tuple, Cell], titles: dict[str, str]) -> list[str]:
    """One row per set, in the file's order: what each set's choices do, across maps
    (config/experiments/ablation.toml reads this way). Without noise: the reduction, time
    and felt-force error per algorithm; with noise: collisions and the goals at the most."""
    out = [
        "## By set",
        "",
        "Means over maps and deadbands. Without noise: reduction %, time to goal s, felt-force RMSE N "
        "(PRF / VFH+; the time of the runs that reached the goal) and the share of ticks within the force "
        "JND; with noise (σ > 0): the collision rate, and the goal rate at the largest σ; passive %: the "
        "least, over the set's cells, share of runs whose both channels stayed passive (eq. 3-18).",
        "",
        "| set | reduction % | time s | felt RMSE N | JND % | collisions % σ = 0 | collisions % σ > 0 "
        "| goal % at max σ | passive % | title |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for name, title in titles.items():
        mine = {k: c for k, c in cells.items() if k[0] == name}
        if not mine:
            continue
        clean = {k: c for k, c in mine.items() if k[4] == 0.0}
        noisy = {k: c for k, c in mine.items() if k[4] > 0.0}
        top = max((k[4] for k in noisy), default=None)

        def per_alg(attr: str, digits: int, pool: dict[tuple, Cell] = clean) -> str:
            values = []
            for alg, _ in ALGORITHMS:
                got = [getattr(c, attr) for k, c in pool.items() if k[2] == alg and getattr(c, attr) is not None]
                values.append(fmt(_mean(got), digits))
            return " / ".join(values)

        out.append(
            f"| {name} | {per_alg('reduction', 1)} | {per_alg('time', 2)} | {per_alg('felt_rmse', 3)} "
            f"| {per_alg('within_jnd', 0)} | {fmt(_mean([c.collisions for c in clean.values()]), 0)} "
            f"| {fmt(_mean([c.collisions for c in noisy.values()]), 0)} "
            f"| {fmt(_mean([c.goals for k, c in noisy.items() if k[4] == top]), 0)} "
            f"| {fmt(min(c.passive for c in mine.values()), 0)} | {title} |"
        )
    return out + [""]


def every_cell_lines(cells: dict[tuple, Cell]) -> list[str]:
    """Every cell of the grid, a row each, its rates and time with their intervals."""
    out = [
        "## Every cell",
        "",
        "Goal and collision rates with their 95 % interval (Wilson's score), the time to goal with "
        "half of its 95 % interval (Student's t); the intervals are over the cell's seeds "
        "(telehaptic/results/intervals.py).",
        "",
        "| set | map | algorithm | deadband | noise m | delay ms | runs | goal % | "
        "collisions % | time s | bandwidth b/s | σ | reduction % | felt RMSE N | JND % |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for key, c in sorted(cells.items()):
        out.append(
            f"| {key[0]} | {key[1]} | {key[2]} | {key[3]} | {key[4]:g} | {key[5]:g} | {c.n} | "
            f"{rate_ci(c.goals, c.goals_ci)} | {rate_ci(c.collisions, c.collisions_ci)} | "
            f"{mean_ci(c.time, c.time_half)} | {c.bandwidth:.1f} | {c.sigma:.2f} | {c.reduction:.1f} | "
            f"{c.felt_rmse:.3f} | {c.within_jnd:.0f} |"
        )
    return out


def render_tables(
    exp_name: str,
    description: str,
    summaries: list[dict[str, Any]],
    errors: list[dict[str, Any]],
    titles: dict[str, str],
    wall_s: float | None = None,
) -> str:
    thesis = read_toml(data_path("experiments", "thesis_results.toml"))
    cells = aggregate(summaries)
    out = [
        f"# Experiment `{exp_name}`: results beside the thesis's",
        "",
        description,
        "",
        f"{len(summaries)} runs"
        + (f", {len(errors)} failed" if errors else "")
        + (f", {wall_s:.0f} s of wall time" if wall_s is not None else "")
        + ".",
        "",
        "Each cell reads **ours / thesis**. Bandwidth is the payload of the deadband-coded feedback "
        "(the summary's `feedback`: the backward wave `s2m_wave`, or the force samples when the band codes "
        "F_s; 32 bits per value sent, per second); σ and Var are "
        "the standard deviation (ddof = 1) and variance of that per-run bandwidth over the runs of the "
        "column (the seeds vary the start pose by up to 3 cm / 3° and the sonar noise's realisation; "
        "without noise the runs barely differ, so σ says little there: the thesis's V-REP runs varied "
        "in more ways); Time is the mean time of the runs that reached the goal; Reduction is the mean of "
        "100·(1 − sent/samples) of that stream; Collisions the share of runs that ended in one; felt "
        "RMSE the RMS of F_m(t) − F_s(t − τ) and JND % the share of ticks where it stays within the "
        "0.1 N force JND (Table 3-2).",
        "",
        "## Summary",
        "",
        *summary_lines(cells, thesis),
        "",
        "## Tables",
        "",
    ]
    out += thesis_tables(cells, thesis, titles)
    out += by_set_lines(cells, titles)
    out += every_cell_lines(cells)
    if errors:
        out += ["", "## Failed runs", ""] + [f"- `{e['key']}`: {e['error']}" for e in errors]
    return "\n".join(out) + "\n"


CSV_FIELDS = (
    "set",
    "map",
    "algorithm",
    "seed",
    "delay_ms",
    "jitter_ms",
    "loss",
    "deadband",
    "noise_m",
    "rate_hz",
    "reached_goal",
    "collided",
    "timed_out",
    "time_s",
    "path_length_m",
    "min_clearance_m",
    "forward_min_j",
    "backward_min_j",
    "transparency_rmse_n",
)
STREAM_FIELDS = ("samples", "sent", "reduction_pct", "payload_bps", "message_bps", "rejected")


def render_csv(summaries: list[dict[str, Any]]) -> str:
    buf = io.StringIO()
    streams = sorted({name for s in summaries for name in s["streams"]})
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(list(CSV_FIELDS) + [f"{st}_{f}" for st in streams for f in STREAM_FIELDS])
    for s in summaries:
        flat = {**s, "forward_min_j": s["energy"]["forward_min_j"], "backward_min_j": s["energy"]["backward_min_j"]}
        w.writerow([flat[f] for f in CSV_FIELDS] + [s["streams"][st][f] for st in streams for f in STREAM_FIELDS])
    return buf.getvalue()


def write_report(
    out: Path,
    exp_name: str,
    description: str,
    records: list[dict[str, Any]],
    titles: dict[str, str],
    wall_s: float | None,
) -> dict:
    """results.json, results.csv and tables.md from the run records; returns the cells
    (`aggregate`) that telehaptic.experiments.figures draws."""

    summaries = [{**r["summary"], "set": r["set"]} for r in records if "summary" in r]
    errors = [r for r in records if "error" in r]
    write_atomically(str(out / "results.json"), json.dumps(summaries, indent=1) + "\n")
    write_atomically(str(out / "results.csv"), render_csv(summaries))
    write_atomically(str(out / "tables.md"), render_tables(exp_name, description, summaries, errors, titles, wall_s))
    return aggregate(summaries)
