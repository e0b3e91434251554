"""VFH+ (Ulrich & Borenstein; thesis sections 2-3-2, 3-1-2) and its force (eq. 3-6).

Angles are in the world frame, counter-clockwise from +x; sector k covers the
direction k*alpha. Where the thesis's transcription of the method has a slip,
the original's meaning is used and the line says so.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from .angles import angle_diff
from .config import VfhConfig

_TWO_PI = 2.0 * math.pi


# --- certainty grid -------------------------------------------------------------


@dataclass(frozen=True)
class Grid:
    """Certainty grid C (section 2-3-2, step 1): cells[iy, ix] in 0 ... c_max."""

    cells: np.ndarray
    origin_m: tuple[float, float]
    cell_size_m: float

    def index(self, xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(ix, iy) of world points; may lie outside the grid."""
        ij = np.floor((np.asarray(xy) - np.asarray(self.origin_m)) / self.cell_size_m).astype(int)
        return ij[..., 0], ij[..., 1]

    def centre(self, ix: np.ndarray, iy: np.ndarray) -> np.ndarray:
        ox, oy = self.origin_m
        return np.stack([ox + (ix + 0.5) * self.cell_size_m, oy + (iy + 0.5) * self.cell_size_m], axis=-1)


def empty_grid(width_m: float, height_m: float, cell_size_m: float, origin_m: tuple[float, float] = (0.0, 0.0)) -> Grid:
    nx = int(math.ceil(width_m / cell_size_m))
    ny = int(math.ceil(height_m / cell_size_m))
    return Grid(np.zeros((ny, nx), dtype=np.uint8), origin_m, cell_size_m)


def update_grid(
    grid: Grid, sensor_xy: np.ndarray, sensor_dir: np.ndarray, ranges_m: np.ndarray, max_range_m: float, vfh: VfhConfig
) -> Grid:
    """Histogramic in-motion update: each reading raises the cell it hit by the
    increment (up to c_max) and lowers the cells on its axis before the hit by
    the decrement; a reading at max range only lowers."""
    cells = grid.cells.astype(np.int16)
    ny, nx = cells.shape
    step = grid.cell_size_m / 2.0
    ranges = np.clip(np.asarray(ranges_m, dtype=float), 0.0, max_range_m)
    n_samples = int(math.ceil(max_range_m / step)) + 1
    t = np.arange(n_samples) * step  # along each axis
    pts = sensor_xy[:, None, :] + sensor_dir[:, None, :] * t[None, :, None]
    ix, iy = grid.index(pts)
    hit = ranges < max_range_m
    hit_xy = sensor_xy + sensor_dir * ranges[:, None]
    hx, hy = grid.index(hit_xy)
    # Samples before the hit cell (strictly closer than the reading) are free.
    before = t[None, :] < (ranges[:, None] - grid.cell_size_m * 0.5)
    inside = (ix >= 0) & (ix < nx) & (iy >= 0) & (iy < ny)
    free = np.zeros(ny * nx, dtype=bool)  # each cell changes once per update
    sel = before & inside
    free[iy[sel] * nx + ix[sel]] = True
    hit_ok = hit & (hx >= 0) & (hx < nx) & (hy >= 0) & (hy < ny)
    hits = np.zeros(ny * nx, dtype=bool)
    hits[hy[hit_ok] * nx + hx[hit_ok]] = True
    free &= ~hits
    flat = cells.reshape(-1)
    flat[free] -= vfh.certainty_decrement
    flat[hits] += vfh.certainty_increment
    np.clip(flat, 0, vfh.certainty_max, out=flat)
    return Grid(flat.reshape(ny, nx).astype(np.uint8), grid.origin_m, grid.cell_size_m)


@dataclass(frozen=True)
class ActiveCells:
    """The occupied cells of the active window C* around the robot centre point."""

    xy: np.ndarray  # (N, 2) cell centres, world frame
    certainty: np.ndarray  # (N,) c_ij
    dist_m: np.ndarray  # (N,) d_ij to the robot centre point
    beta_rad: np.ndarray  # (N,) eq. 2-15, direction from the robot to the cell


def active_window(grid: Grid, x_m: float, y_m: float, vfh: VfhConfig) -> ActiveCells:
    """Occupied cells within (w_s - 1)/2 cells of the robot (the circular window)."""
    reach = vfh.d_max_m
    ix0, iy0 = grid.index(np.array([x_m - reach, y_m - reach]))
    ix1, iy1 = grid.index(np.array([x_m + reach, y_m + reach]))
    ny, nx = grid.cells.shape
    x0, y0 = max(int(ix0), 0), max(int(iy0), 0)
    x1, y1 = min(int(ix1), nx - 1), min(int(iy1), ny - 1)
    if x1 < x0 or y1 < y0:
        return _no_cells()
    sub = grid.cells[y0 : y1 + 1, x0 : x1 + 1]
    jy, jx = np.nonzero(sub)
    if jy.size == 0:
        return _no_cells()
    xy = grid.centre(jx + x0, jy + y0)
    dx, dy = xy[:, 0] - x_m, xy[:, 1] - y_m
    dist = np.hypot(dx, dy)
    keep = dist <= reach
    return ActiveCells(
        xy[keep], sub[jy, jx][keep].astype(float), dist[keep], np.arctan2(dy[keep], dx[keep])
    )  # eq. 2-15


def _no_cells() -> ActiveCells:
    z = np.zeros(0)
    return ActiveCells(np.zeros((0, 2)), z, z, z)


# --- histograms -----------------------------------------------------------------


def magnitudes(certainty: np.ndarray, dist_m: np.ndarray, vfh: VfhConfig) -> np.ndarray:
    """m_ij = c_ij^2 (a - b d_ij^2), eq. 2-16, with a from eq. 2-17.

    Calibration (config/defaults.toml, vfh.magnitude_b_per_m2): certainty is
    taken as c/c_max so that the thresholds tau keep the thesis's values.
    """
    c = certainty / vfh.certainty_max
    return c**2 * (vfh.magnitude_a - vfh.magnitude_b_per_m2 * dist_m**2)


def enlargement_angle(dist_m: np.ndarray, r_rs_m: float) -> np.ndarray:
    """gamma_ij = arcsin(r_{r+s} / d_ij), eq. 2-18; a cell inside r_{r+s} blocks a half plane."""
    with np.errstate(divide="ignore"):
        ratio = np.where(dist_m > 0.0, r_rs_m / np.maximum(dist_m, 1e-12), 1.0)
    return np.arcsin(np.clip(ratio, 0.0, 1.0))


def polar_histogram(
    beta_rad: np.ndarray, gamma_rad: np.ndarray, m: np.ndarray, n_sectors: int, how: str = "max"
) -> np.ndarray:
    """H^p_k by sum (eq. 2-19) or by max (eq. 2-21) of m_ij h'_ij (eq. 2-20)."""
    hist = np.zeros(n_sectors)
    if m.size == 0:
        return hist
    sector_angles = np.arange(n_sectors) * (_TWO_PI / n_sectors)
    off = (sector_angles[None, :] - beta_rad[:, None] + math.pi) % _TWO_PI - math.pi
    h = np.abs(off) <= gamma_rad[:, None] + 1e-12  # eq. 2-20
    weighted = np.where(h, m[:, None], 0.0)
    if how == "sum":
        return weighted.sum(axis=0)  # eq. 2-19
    if how == "max":
        return weighted.max(axis=0)  # eq. 2-21
    raise ValueError(f"unknown VFH+ histogram {how!r}")


def binary_histogram(polar: np.ndarray, previous: np.ndarray, tau_low: float, tau_high: float) -> np.ndarray:
    """H^b with hysteresis, eq. 2-22 (the third case keeps the previous *binary* value;
    the thesis's H^p_{k,i-1} there is a slip)."""
    out = previous.copy()
    out[polar > tau_high] = 1
    out[polar < tau_low] = 0
    return out


def turning_limits(
    cells: ActiveCells,
    x_m: float,
    y_m: float,
    theta_rad: float,
    turn_radius_m: float,
    r_rs_m: float,
    min_certainty: float,
) -> tuple[float, float]:
    """(phi_r, phi_l), the limit angles of eq. 2-23 ... 2-25.

    Trajectory centres of eq. 2-23 in this frame (x east, angles from +x):
    right at r (sin th, -cos th), left at r (-sin th, cos th). A cell blocks a
    side when d^2 < (r + r_{r+s})^2 (eq. 2-25; the thesis drops the square).
    phi_r/phi_l start at phi_b = theta + pi and move to the blocked direction
    closest to theta on their side (the paper's loop; the thesis's "not
    satisfied" in step (a) is a slip).
    """
    sel = cells.certainty >= min_certainty
    if not np.any(sel):
        return theta_rad - math.pi, theta_rad + math.pi
    xy, beta = cells.xy[sel], cells.beta_rad[sel]
    s, c = math.sin(theta_rad), math.cos(theta_rad)
    centre_r = np.array([x_m + turn_radius_m * s, y_m - turn_radius_m * c])  # eq. 2-23
    centre_l = np.array([x_m - turn_radius_m * s, y_m + turn_radius_m * c])
    d2_r = np.sum((xy - centre_r) ** 2, axis=1)  # eq. 2-24
    d2_l = np.sum((xy - centre_l) ** 2, axis=1)
    reach2 = (turn_radius_m + r_rs_m) ** 2
    dev = (beta - theta_rad + math.pi) % _TWO_PI - math.pi  # left of theta > 0
    right_block = (dev <= 0.0) & (d2_r < reach2)  # eq. 2-25
    left_block = (dev >= 0.0) & (d2_l < reach2)
    dev_r = float(np.max(dev[right_block])) if np.any(right_block) else -math.pi
    dev_l = float(np.min(dev[left_block])) if np.any(left_block) else math.pi
    return theta_rad + dev_r, theta_rad + dev_l


def masked_histogram(binary: np.ndarray, theta_rad: float, phi_r: float, phi_l: float) -> np.ndarray:
    """H^m, eq. 2-26: free (0) where H^b is free and the direction lies between
    phi_r and phi_l through theta."""
    n = binary.size
    sector_angles = np.arange(n) * (_TWO_PI / n)
    dev = (sector_angles - theta_rad + math.pi) % _TWO_PI - math.pi
    lo, hi = mask_bounds(theta_rad, phi_r, phi_l)
    reachable = (dev > lo) & (dev < hi)
    return np.where((binary == 0) & reachable, 0, 1).astype(np.uint8)


def mask_bounds(theta_rad: float, phi_r: float, phi_l: float) -> tuple[float, float]:
    """The reachable deviations from theta of eq. 2-26, (lo, hi): phi_r to the right, in
    [-2 pi, 0], and phi_l to the left, in [0, 2 pi]."""
    lo = angle_diff(phi_r, theta_rad)  # in [-pi, 0]: phi_r is to the right
    if lo > 0.0:
        lo -= _TWO_PI
    hi = angle_diff(phi_l, theta_rad)  # in [0, pi]: phi_l is to the left
    if hi < 0.0:
        hi += _TWO_PI
    return lo, hi


def window_polar(grid: Grid, x_m: float, y_m: float, vfh: VfhConfig, r_rs_m: float) -> tuple[ActiveCells, np.ndarray]:
    """The active window's occupied cells and the polar histogram H^p they make (eq. 2-15
    ... 2-21): the step of vfh_step that a compiled kernel may do instead (VfhKernels)."""
    cells = active_window(grid, x_m, y_m, vfh)
    m = magnitudes(cells.certainty, cells.dist_m, vfh)
    polar = polar_histogram(cells.beta_rad, enlargement_angle(cells.dist_m, r_rs_m), m, vfh.n_sectors, vfh.histogram)
    return cells, polar


# --- steering direction -------------------------------------------------------


def openings(masked: np.ndarray) -> list[tuple[int, int]]:
    """Runs of free sectors as (k_r, k_l), right border first, k_l >= k_r
    (k_l may exceed n for a run across sector 0). [] when everything is
    blocked; [(0, n - 1)] when everything is free."""
    n = masked.size
    free = masked == 0
    if not free.any():
        return []
    if free.all():
        return [(0, n - 1)]
    start = int(np.argmin(free))  # a blocked sector
    runs: list[tuple[int, int]] = []
    k_r = None
    for j in range(1, n + 1):
        k = start + j
        if free[k % n]:
            if k_r is None:
                k_r = k
        elif k_r is not None:
            runs.append((k_r % n, k_r % n + (k - 1 - k_r)))
            k_r = None
    return runs


def sector_distance(c1: float, c2: float, n: int) -> float:
    """Delta(c1, c2) = min(|c1 - c2|, |c1 - c2 - n|, |c1 - c2 + n|), eq. 2-30."""
    d = (c1 - c2) % n
    return min(d, n - d)


def candidates(runs: list[tuple[int, int]], k_t: float, s_max: int, n: int) -> list[float]:
    """Candidate directions of eq. 2-27 (narrow) and 2-28 (wide), modulo n."""
    out: list[float] = []
    for k_r, k_l in runs:
        width = k_l - k_r + 1
        if width >= n:  # all free: the target itself
            out.append(k_t % n)
            continue
        if width > s_max:  # wide opening
            c_r = k_r + s_max / 2.0  # eq. 2-28
            c_l = k_l - s_max / 2.0
            out += [c_r % n, c_l % n]
            for kt in (k_t, k_t + n, k_t - n):
                if c_r <= kt <= c_l:
                    out.append(kt % n)
                    break
        else:  # narrow opening
            out.append(((k_r + k_l) / 2.0) % n)  # eq. 2-27
    return out


def cost(c: float, k_t: float, k_theta: float, k_prev: float, mu: tuple[float, float, float], n: int) -> float:
    """g(c) of eq. 2-29."""
    return (
        mu[0] * sector_distance(c, k_t, n)
        + mu[1] * sector_distance(c, k_theta, n)
        + mu[2] * sector_distance(c, k_prev, n)
    )


def select_direction(
    cands: list[float], k_t: float, k_theta: float, k_prev: float, mu: tuple[float, float, float], n: int
) -> float | None:
    """The candidate of least cost (eq. 2-29), ties to the first; None if there is none."""
    if not cands:
        return None
    costs = [cost(c, k_t, k_theta, k_prev, mu, n) for c in cands]
    return cands[int(np.argmin(costs))]


def touching_magnitude(vfh: VfhConfig, r_rs_m: float) -> float:
    """m_ref of eq. 3-6's normalisation: eq. 2-16 for a fully certain cell at d = r_{r+s}."""
    return vfh.magnitude_a - vfh.magnitude_b_per_m2 * r_rs_m**2


def force_from_polar(polar: np.ndarray, theta_rad: float, vfh: VfhConfig, r_rs_m: float) -> tuple[float, float]:
    """eq. 3-6: F_s = psi * max H^p over the sectors within +-30 deg of the heading.

    Normalised to [0, 1] between tau_low, below which VFH+ itself calls a
    sector free (eq. 2-22), and the density of a fully certain cell touching the
    enlarged robot (d = r_{r+s}): a direction the planner finds free gives no
    force. Returns (force, world direction of the max sector).
    """
    n = polar.size
    sector_angles = np.arange(n) * (_TWO_PI / n)
    dev = np.abs((sector_angles - theta_rad + math.pi) % _TWO_PI - math.pi)
    near = dev <= math.radians(vfh.force_half_width_deg) + 1e-9
    if not near.any():
        return 0.0, theta_rad
    k_best = int(np.flatnonzero(near)[np.argmax(polar[near])])
    m_ref = touching_magnitude(vfh, r_rs_m)
    level = float(np.clip((polar[k_best] - vfh.tau_low) / (m_ref - vfh.tau_low), 0.0, 1.0))
    return vfh.psi * level, float(sector_angles[k_best])


# --- one VFH+ step --------------------------------------------------------------


@dataclass(frozen=True)
class VfhState:
    grid: Grid
    binary: np.ndarray
    k_prev: float | None = None


@dataclass(frozen=True)
class VfhResult:
    """Everything one step computed (the telemetry shows the histograms)."""

    polar: np.ndarray
    binary: np.ndarray
    masked: np.ndarray
    phi_r: float
    phi_l: float
    candidates: list[float]
    direction_rad: float | None  # phi_n = alpha * k_n; None when all is blocked
    force: float  # eq. 3-6, in [0, psi]
    force_vec: np.ndarray = field(default_factory=lambda: np.zeros(2))  # robot frame


def initial_state(width_m: float, height_m: float, vfh: VfhConfig) -> VfhState:
    return VfhState(empty_grid(width_m, height_m, vfh.cell_size_m), np.zeros(vfh.n_sectors, dtype=np.uint8))


@dataclass(frozen=True)
class VfhRobot:
    """What VFH+ takes of the robot, fixed for a session: its sonars' range, the radius it
    sweeps (r_r of eq. 2-21's r_r+s) and its turn-rate limit (the turning radius of §2-3-2)."""

    max_range_m: float
    radius_m: float
    max_turn_rate_radps: float


@dataclass(frozen=True)
class VfhScan:
    """One perception step's inputs in the world frame: the robot's pose, speed and goal, and
    where each sonar sits and looks, with its reading."""

    x_m: float
    y_m: float
    theta_rad: float
    speed_mps: float
    goal_xy: tuple[float, float]
    sensor_xy: np.ndarray
    sensor_dir: np.ndarray
    ranges_m: np.ndarray


@dataclass(frozen=True)
class VfhKernels:
    """The steps of vfh_step that cost the most: the grid update, the window with its polar
    histogram, the turning limits, the masked histogram and the force. REFERENCE is this
    module's numpy; the slave passes its compiled kernels of the same arithmetic when it
    has them (slave/fast.py)."""

    update_grid: Callable[[Grid, np.ndarray, np.ndarray, np.ndarray, float, VfhConfig], Grid]
    window_polar: Callable[[Grid, float, float, VfhConfig, float], tuple[ActiveCells, np.ndarray]]
    turning_limits: Callable[[ActiveCells, float, float, float, float, float, float], tuple[float, float]]
    masked_histogram: Callable[[np.ndarray, float, float, float], np.ndarray]
    force_from_polar: Callable[[np.ndarray, float, VfhConfig, float], tuple[float, float]]


REFERENCE = VfhKernels(update_grid, window_polar, turning_limits, masked_histogram, force_from_polar)


def vfh_step(
    state: VfhState, scan: VfhScan, robot: VfhRobot, vfh: VfhConfig, kernels: VfhKernels = REFERENCE
) -> tuple[VfhResult, VfhState]:
    """Grid update, the three histograms, the steering direction and the force."""
    x_m, y_m, theta_rad, speed_mps, goal_xy = scan.x_m, scan.y_m, scan.theta_rad, scan.speed_mps, scan.goal_xy
    max_range_m, robot_radius_m, max_turn_rate_radps = robot.max_range_m, robot.radius_m, robot.max_turn_rate_radps
    grid = kernels.update_grid(state.grid, scan.sensor_xy, scan.sensor_dir, scan.ranges_m, max_range_m, vfh)
    n = vfh.n_sectors
    r_rs = robot_radius_m + vfh.safety_distance_m
    cells, polar = kernels.window_polar(grid, x_m, y_m, vfh, r_rs)
    binary = binary_histogram(polar, state.binary, vfh.tau_low, vfh.tau_high)
    turn_r = max(vfh.min_turning_radius_m, abs(speed_mps) / max_turn_rate_radps)
    phi_r, phi_l = kernels.turning_limits(cells, x_m, y_m, theta_rad, turn_r, r_rs, vfh.mask_certainty_min)
    masked = kernels.masked_histogram(binary, theta_rad, phi_r, phi_l)
    alpha = _TWO_PI / n
    k_t = (math.atan2(goal_xy[1] - y_m, goal_xy[0] - x_m) % _TWO_PI) / alpha
    k_theta = (theta_rad % _TWO_PI) / alpha
    k_prev = state.k_prev if state.k_prev is not None else k_theta
    cands = candidates(openings(masked), k_t, vfh.s_max_sectors, n)
    k_n = select_direction(cands, k_t, k_theta, k_prev, vfh.mu, n)
    force, force_dir = kernels.force_from_polar(polar, theta_rad, vfh, r_rs)
    rel = force_dir - theta_rad
    force_vec = -force * np.array([math.cos(rel), math.sin(rel)])
    result = VfhResult(
        polar, binary, masked, phi_r, phi_l, cands, None if k_n is None else k_n * alpha, force, force_vec
    )
    return result, VfhState(grid, binary, k_n if k_n is not None else state.k_prev)
