"""The compiled perception (slave/_perception.pyx), or why there is none.

The extension is built at install when a C compiler is there (pyproject.toml's
`ext-modules`, optional); without it, or with TELEHAPTIC_PERCEPTION=reference in the
environment, perception runs on the numpy reference, which gives the same doubles more
slowly. The drivers say which, once (`perception_notice`).
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable
from types import ModuleType

import numpy as np

from telehaptic.common import prf, sonar, vfh
from telehaptic.common.config import PrfConfig, VfhConfig

REFERENCE_ENV = "TELEHAPTIC_PERCEPTION"  # "reference": the numpy reference even when compiled
KERNELS_VERSION = 2  # the build of slave/_perception.pyx this module calls


def _load() -> tuple[ModuleType | None, str | None]:
    if os.environ.get(REFERENCE_ENV, "") == "reference":
        return None, f"{REFERENCE_ENV}=reference"
    try:
        from telehaptic.slave import _perception
    except ImportError as exc:
        return None, f"the compiled extension is not installed ({exc}; a C compiler at install builds it)"
    if getattr(_perception, "KERNELS_VERSION", None) != KERNELS_VERSION:
        return None, "the compiled extension is of another version (pip install --no-deps -e . builds it anew)"
    return _perception, None


KERNELS, WHY_REFERENCE = _load()


def perception_notice() -> str | None:
    """One line when perception runs on the reference, else None."""
    if KERNELS is not None:
        return None
    return f"perception runs on the numpy reference, not the compiled kernels: {WHY_REFERENCE}"


def _update_grid(
    grid: vfh.Grid,
    sensor_xy: np.ndarray,
    sensor_dir: np.ndarray,
    ranges_m: np.ndarray,
    max_range_m: float,
    cfg: VfhConfig,
) -> vfh.Grid:
    """vfh.update_grid by the compiled kernel."""
    assert KERNELS is not None
    cells = np.ascontiguousarray(grid.cells)
    out = np.empty_like(cells)
    marks = np.zeros(cells.size, dtype=np.uint8)
    touched = np.empty(cells.size, dtype=np.intp)  # each cell is noted once
    KERNELS.update_grid(
        cells,
        out,
        np.ascontiguousarray(sensor_xy, dtype=float),
        np.ascontiguousarray(sensor_dir, dtype=float),
        np.ascontiguousarray(ranges_m, dtype=float),
        max_range_m,
        *grid.origin_m,
        grid.cell_size_m,
        cfg.certainty_decrement,
        cfg.certainty_increment,
        cfg.certainty_max,
        marks,
        touched,
    )
    return vfh.Grid(out, grid.origin_m, grid.cell_size_m)


def _window_polar(
    grid: vfh.Grid, x_m: float, y_m: float, cfg: VfhConfig, r_rs_m: float
) -> tuple[vfh.ActiveCells, np.ndarray]:
    """vfh.window_polar by the compiled kernel."""
    assert KERNELS is not None
    side = int(math.ceil(2.0 * cfg.d_max_m / grid.cell_size_m)) + 2  # the window's cells each way, and room
    room = min(side * side, grid.cells.size)
    xy, certainty, dist, beta = np.empty((room, 2)), np.empty(room), np.empty(room), np.empty(room)
    polar = np.empty(cfg.n_sectors)
    count = KERNELS.window_polar(
        np.ascontiguousarray(grid.cells),
        *grid.origin_m,
        grid.cell_size_m,
        x_m,
        y_m,
        cfg.d_max_m,
        float(cfg.certainty_max),
        cfg.magnitude_a,
        cfg.magnitude_b_per_m2,
        r_rs_m,
        cfg.histogram == "max",
        xy,
        certainty,
        dist,
        beta,
        polar,
        np.zeros(cfg.n_sectors, dtype=np.intc),
    )
    return vfh.ActiveCells(xy[:count], certainty[:count], dist[:count], beta[:count]), polar


def _turning_limits(
    cells: vfh.ActiveCells,
    x_m: float,
    y_m: float,
    theta_rad: float,
    turn_radius_m: float,
    r_rs_m: float,
    min_certainty: float,
) -> tuple[float, float]:
    """vfh.turning_limits by the compiled kernel."""
    assert KERNELS is not None
    s, c, reach2 = math.sin(theta_rad), math.cos(theta_rad), (turn_radius_m + r_rs_m) ** 2
    return KERNELS.turning_limits(
        np.ascontiguousarray(cells.xy),
        np.ascontiguousarray(cells.certainty),
        np.ascontiguousarray(cells.beta_rad),
        x_m,
        y_m,
        theta_rad,
        s,
        c,
        turn_radius_m,
        reach2,
        min_certainty,
    )


def _masked_histogram(binary: np.ndarray, theta_rad: float, phi_r: float, phi_l: float) -> np.ndarray:
    """vfh.masked_histogram by the compiled kernel (its bounds as the reference makes them)."""
    assert KERNELS is not None
    lo, hi = vfh.mask_bounds(theta_rad, phi_r, phi_l)
    out = np.empty(binary.size, dtype=np.uint8)
    KERNELS.masked_histogram(np.ascontiguousarray(binary, dtype=np.uint8), theta_rad, lo, hi, out)
    return out


def _force_from_polar(polar: np.ndarray, theta_rad: float, cfg: VfhConfig, r_rs_m: float) -> tuple[float, float]:
    """vfh.force_from_polar by the compiled kernel."""
    assert KERNELS is not None
    m_ref = vfh.touching_magnitude(cfg, r_rs_m)
    half_width_rad = math.radians(cfg.force_half_width_deg)
    level, k_best = KERNELS.force_from_polar(np.ascontiguousarray(polar), theta_rad, half_width_rad, cfg.tau_low, m_ref)
    if k_best < 0:
        return 0.0, theta_rad
    return cfg.psi * level, k_best * (2.0 * math.pi / polar.size)


def _column_median(rows: np.ndarray) -> np.ndarray:
    """sonar.column_median by the compiled kernel."""
    assert KERNELS is not None
    out = np.empty(rows.shape[1])
    KERNELS.median_columns(np.ascontiguousarray(rows, dtype=float), out)
    return out


PrfForce = Callable[[np.ndarray, np.ndarray, PrfConfig], tuple[np.ndarray, float]]
PRF_SHAPES = {"linear": 0, "cosine": 1, "shifted_cosine": 2}
PRF_AGGREGATIONS = {"max_min": 0, "sum": 1, "mean": 2}


def _prf_force(points: np.ndarray, velocity: np.ndarray, prf_cfg: PrfConfig) -> tuple[np.ndarray, float]:
    """prf.prf_force by the compiled kernel: the regions' lengths and radii as the reference
    makes them (eq. 2-9, 2-10), the risk and its aggregation per point in C."""
    assert KERNELS is not None
    vx, vy = float(velocity[0]), float(velocity[1])
    speed = float(np.hypot(vx, vy))  # numpy's hypot is the C library's, as the kernel's
    ax, ay = (vx / speed, vy / speed) if speed > 0.0 else (1.0, 0.0)
    l_crit = prf.stopping_distance(speed, prf_cfg.a_max)
    l_out = l_crit + prf.lookahead_distance(speed, prf_cfg.t_ahead_s)
    r_out = prf_cfg.r_pz_m + prf_cfg.d_min_m
    tx, ty = KERNELS.prf_total(
        np.ascontiguousarray(points, dtype=float).reshape(-1, 2),
        ax,
        ay,
        l_crit,
        l_out,
        prf_cfg.r_pz_m,
        r_out,
        r_out**2,
        PRF_SHAPES[prf_cfg.shape],
        PRF_AGGREGATIONS[prf_cfg.aggregation],
    )
    scalar = prf_cfg.psi * (0.0 if -tx < 0.0 else (1.0 if -tx > 1.0 else -tx)) + 0.0  # + 0.0: no -0.0
    return np.array([prf_cfg.psi * tx + 0.0, prf_cfg.psi * ty + 0.0]), scalar


PRF_FORCE: PrfForce
if KERNELS is None:
    VFH_KERNELS, COLUMN_MEDIAN, PRF_FORCE = vfh.REFERENCE, sonar.column_median, prf.prf_force
else:
    VFH_KERNELS = vfh.VfhKernels(_update_grid, _window_polar, _turning_limits, _masked_histogram, _force_from_polar)
    COLUMN_MEDIAN = _column_median
    PRF_FORCE = _prf_force
