"""PNG figures of an experiment report (matplotlib, no display needed).

Figures that show a single run re-run it with a trace (runs are
deterministic for their seed): map 2, seed 0, 200 ms of delay. The 22 traced
runs go first, on the experiment's --jobs workers; the drawing follows.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import partial
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")  # no display: chosen before pyplot loads
import matplotlib.pyplot as plt

from telehaptic.common.automaton import State
from telehaptic.common.maps import MapSpec
from telehaptic.configfile import load_config
from telehaptic.drivers.sim import Trace, run_sim
from telehaptic.experiments.executors import worker_pool
from telehaptic.maps_io import load_map
from telehaptic.results.cells import find
from telehaptic.results.report import NOISE_LEVELS
from telehaptic.session import SessionOptions

COLORS = {"prf": "tab:blue", "vfh": "tab:orange"}
NAMES = {"prf": "PRF", "vfh": "VFH+"}


@dataclass(frozen=True)
class TracedRun:
    """One run a figure shows."""

    map_name: str
    algorithm: str
    seed: int = 0
    delay_ms: float = 200.0
    deadband: str = "none"


Traced = dict[TracedRun, tuple[MapSpec, Trace, dict[str, Any]]]
SEEDS = 3  # the trajectories' seeds per map and algorithm
FORCE_RUNS = [TracedRun("map2", alg) for alg in ("prf", "vfh")]
BAND_RUNS = [TracedRun("map2", alg, deadband="relative:0.2") for alg in ("prf", "vfh")]
PATH_RUNS = [
    TracedRun(m, alg, seed, delay_ms=0.0)
    for m in ("map1", "map2", "map3")
    for alg in ("prf", "vfh")
    for seed in range(SEEDS)
]


def _trace(profile: str, overrides: tuple[str, ...], run: TracedRun) -> tuple[MapSpec, Trace, dict[str, Any]]:
    cfg = load_config(overrides=overrides, profile=profile)
    spec = load_map(run.map_name, cfg.robot.body_radius_m)
    tr = Trace()
    opts = SessionOptions(
        map=run.map_name,
        algorithm=run.algorithm,
        seed=run.seed,
        delay_ms=run.delay_ms,
        deadband=run.deadband,
        profile=profile,
    )
    return spec, tr, run_sim(opts, cfg, spec, tr)


def trace_runs(
    runs: list[TracedRun], overrides: tuple[str, ...] = (), jobs: int = 1, profile: str = "default"
) -> Traced:
    """The runs, traced, on `profile` with `overrides`; on `jobs` worker processes when more than one."""
    trace = partial(_trace, profile, overrides)
    if jobs <= 1:
        return {run: trace(run) for run in runs}

    with worker_pool(jobs) as pool:
        return dict(zip(runs, pool.map(trace, runs), strict=True))


def _draw_map(ax, spec) -> None:
    w, h = spec.size_m
    ax.plot([0, w, w, 0, 0], [0, 0, h, h, 0], color="k", lw=1.5)
    for wall in spec.walls:
        ax.plot(
            [wall.start[0], wall.end[0]],
            [wall.start[1], wall.end[1]],
            color="k",
            lw=max(1.5, wall.thickness_m * 30),
            solid_capstyle="round",
        )
    for c in spec.circles:
        ax.add_patch(plt.Circle(c.center, c.radius_m, color="0.45"))
    ax.add_patch(plt.Circle(spec.goal[:2], spec.goal[2], color="tab:red", alpha=0.6))
    ax.plot(*spec.start[:2], marker="o", color="k", ms=4)
    ax.set_xlim(-0.2, w + 0.2)
    ax.set_ylim(-0.2, h + 0.2)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")


def force_prf_vs_vfh(path: Path, traced: Traced) -> None:
    """cf. Fig. 5-1: the repulsive force F_s of PRF and VFH+ on the same run set-up."""
    fig, axes = plt.subplots(1, 2, figsize=(10, 3.4), sharey=True)
    for ax, run in zip(axes, FORCE_RUNS, strict=True):
        alg = run.algorithm
        _, tr, _ = traced[run]
        ax.plot(tr.t_s, tr.force_s, color=COLORS[alg], lw=1.2)
        ax.set_title(f"{NAMES[alg]}: F_s on map 2, 200 ms delay")
        ax.set_xlabel("time (s)")
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("repulsive force F_s (N)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def deadband_sent_vs_felt(path: Path, traced: Traced) -> None:
    """cf. Fig. 5-2: the force generated at the robot and the force felt at the wheel,
    with the backward wave samples the relative deadband let through."""
    fig, axes = plt.subplots(2, 1, figsize=(10, 5.5), sharex=True)
    for ax, run in zip(axes, BAND_RUNS, strict=True):
        alg = run.algorithm
        _, tr, s = traced[run]
        ax.plot(tr.t_s, tr.force_s, color=COLORS[alg], lw=1.2, label="F_s generated at the robot")
        ax.plot(tr.t_s, tr.force_m, color="k", lw=1.0, alpha=0.75, label="F_m felt at the wheel")
        sent = [t for t, flag in zip(tr.t_s, tr.s2m_sent, strict=True) if flag]
        ax.plot(
            sent,
            [0.0] * len(sent),
            "|",
            color="tab:red",
            ms=8,
            label=f"v_s samples sent ({s['streams']['s2m_wave']['reduction_pct']:.1f} % withheld)",
        )
        ax.set_title(f"{NAMES[alg]}, map 2, 200 ms delay, relative deadband 0.2")
        ax.set_ylabel("force (N)")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8, loc="upper right")
    axes[1].set_xlabel("time (s)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def trajectories(path: Path, traced: Traced) -> None:
    """The robot's path on each map, PRF and VFH+, several seeds (no delay)."""
    fig, axes = plt.subplots(1, 3, figsize=(15, 5.2))
    for ax, map_name in zip(axes, ("map1", "map2", "map3"), strict=True):
        runs = [r for r in PATH_RUNS if r.map_name == map_name]
        for run in runs:
            _, tr, s = traced[run]
            color, first = COLORS[run.algorithm], run.seed == 0
            ax.plot(tr.x_m, tr.y_m, color=color, lw=0.9, alpha=0.8, label=NAMES[run.algorithm] if first else None)
            unsafe = [(x, y) for x, y, q in zip(tr.x_m, tr.y_m, tr.state, strict=True) if q == State.UNSAFE]
            if unsafe:
                ax.plot(*zip(*unsafe, strict=True), ".", color="tab:red", ms=2)
            if s["collided"]:
                ax.plot(tr.x_m[-1], tr.y_m[-1], "x", color="tab:red", ms=8)
        _draw_map(ax, traced[runs[0]][0])
        ax.set_title(f"{map_name}: {SEEDS} seeds each (red: unsafe take-over)")
        ax.legend(fontsize=8, loc="lower right")
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def noise_curves(path: Path, cells: dict) -> bool:
    """Reduction and collision rate against sonar noise (set 4), mean over the maps."""

    fig, (ax_r, ax_c) = plt.subplots(1, 2, figsize=(11, 4))
    drawn = False
    for alg in ("prf", "vfh"):
        for deadband, style in (("relative:0.2", "-"), ("constant:0.1", "--")):
            xs, red, col = [], [], []
            for noise in NOISE_LEVELS:
                found = [
                    c
                    for m in ("map1", "map2", "map3")
                    if (c := find(cells, "set4", m, alg, deadband, noise)) is not None
                ]
                if found:
                    xs.append(noise)
                    red.append(sum(c.reduction for c in found) / len(found))
                    col.append(sum(c.collisions for c in found) / len(found))
            if xs:
                drawn = True
                label = f"{NAMES[alg]}, {deadband}"
                ax_r.plot(xs, red, style, marker="o", color=COLORS[alg], label=label)
                ax_c.plot(xs, col, style, marker="o", color=COLORS[alg], label=label)
    if drawn:
        for ax, label in ((ax_r, "reduction of s2m_wave (%)"), (ax_c, "runs ending in a collision (%)")):
            ax.set_xscale("log")
            ax.set_xlabel("sonar noise σ (m)")
            ax.set_ylabel(label)
            ax.grid(alpha=0.3, which="both")
            ax.legend(fontsize=8)
        ax_r.set_ylim(0, 100)
        ax_c.set_ylim(-2, 102)
        ax_r.set_title("Compression under noise (set 4, mean of maps 1-3)")
        ax_c.set_title("Collisions under noise (set 4, mean of maps 1-3)")
        fig.tight_layout()
        fig.savefig(path, dpi=110)
    plt.close(fig)
    return drawn


def make_figures(
    folder: Path, cells: dict, overrides: tuple[str, ...] = (), jobs: int = 1, profile: str = "default"
) -> list[Path]:
    """The figures; the single runs they re-run use the experiment's first set's profile and
    `set` overrides."""
    folder.mkdir(parents=True, exist_ok=True)
    traced = trace_runs(FORCE_RUNS + BAND_RUNS + PATH_RUNS, overrides, jobs, profile)
    made = []
    for name, fn in (
        ("force_prf_vs_vfh.png", force_prf_vs_vfh),
        ("deadband_sent_vs_felt.png", deadband_sent_vs_felt),
        ("trajectories.png", trajectories),
    ):
        fn(folder / name, traced)
        made.append(folder / name)
    if noise_curves(folder / "noise.png", cells):
        made.append(folder / "noise.png")
    return made
