"""Parametric Risk Field (section 2-3-1, Table 3-1), radial risk direction.

Geometry, in the robot frame with the velocity vector v:
  * critical region: all points within r_pz of the segment from the robot
    centre to d_stop along v (eq. 2-9);
  * outline: all points within r_pz + d_min of the segment to
    d_stop + d_ahead along v (eq. 2-10).
For a point p, d is its distance to the critical region and d0 the length,
along the same normal, from the critical boundary to the outline (Fig. 2-4);
the risk is eq. 2-11 with the shape p(d/d0) of eq. 2-12, 2-13 or 2-14.
"""

from __future__ import annotations

import numpy as np

from .config import PrfConfig


def stopping_distance(speed_mps: float, a_max: float) -> float:
    """d_stop = |v|^2 / (2 a_max), eq. 2-9."""
    return speed_mps**2 / (2.0 * a_max)


def lookahead_distance(speed_mps: float, t_ahead_s: float) -> float:
    """d_ahead = |v| t_ahead, eq. 2-10."""
    return speed_mps * t_ahead_s


def shape(x: np.ndarray, kind: str) -> np.ndarray:
    """p(d/d0) for x = d/d0 in [0, 1]."""
    if kind == "linear":
        return 1.0 - x  # eq. 2-12
    if kind == "cosine":
        return 0.5 * np.cos(x * np.pi) + 0.5  # eq. 2-13
    if kind == "shifted_cosine":
        return np.cos(x * np.pi / 2.0 + np.pi / 2.0) + 1.0  # eq. 2-14
    raise ValueError(f"unknown PRF shape {kind!r}")


def _disc_exit(b: np.ndarray, n: np.ndarray, c: np.ndarray, radius: float) -> np.ndarray:
    """Largest t with |b + t n - c| = radius (NaN where the ray misses)."""
    w = b - c
    wn = np.einsum("ij,ij->i", w, n)
    disc = wn**2 - np.einsum("ij,ij->i", w, w) + radius**2
    with np.errstate(invalid="ignore"):
        return np.where(disc >= 0.0, -wn + np.sqrt(np.maximum(disc, 0.0)), np.nan)


def _slab_exit(
    b_a: np.ndarray, b_e: np.ndarray, n_a: np.ndarray, n_e: np.ndarray, length: float, half_width: float
) -> np.ndarray:
    """Exit t of the ray from the rectangle 0<=a<=length, |e|<=half_width (NaN if missed)."""
    t_lo = np.full(b_a.shape, -np.inf)
    t_hi = np.full(b_a.shape, np.inf)
    for pos, dirn, lo, hi in ((b_a, n_a, 0.0, length), (b_e, n_e, -half_width, half_width)):
        with np.errstate(divide="ignore", invalid="ignore"):
            t1 = (lo - pos) / dirn
            t2 = (hi - pos) / dirn
        parallel = np.abs(dirn) < 1e-12
        inside = (pos >= lo) & (pos <= hi)
        near = np.where(parallel, np.where(inside, -np.inf, np.inf), np.minimum(t1, t2))
        far = np.where(parallel, np.where(inside, np.inf, -np.inf), np.maximum(t1, t2))
        t_lo = np.maximum(t_lo, near)
        t_hi = np.minimum(t_hi, far)
    return np.where((t_lo <= t_hi) & (t_hi >= 0.0), t_hi, np.nan)


def risk(points: np.ndarray, velocity: np.ndarray, prf: PrfConfig) -> np.ndarray:
    """P(p, v) of eq. 2-11 for each robot-frame point (N x 2) at velocity v (2,)."""
    points = np.atleast_2d(np.asarray(points, dtype=float))
    velocity = np.asarray(velocity, dtype=float)
    speed = float(np.hypot(velocity[0], velocity[1]))
    axis = velocity / speed if speed > 0.0 else np.array([1.0, 0.0])
    perp = np.array([-axis[1], axis[0]])
    l_crit = stopping_distance(speed, prf.a_max)  # eq. 2-9
    l_out = l_crit + lookahead_distance(speed, prf.t_ahead_s)  # eq. 2-10
    r_crit = prf.r_pz_m
    r_out = prf.r_pz_m + prf.d_min_m

    s = np.clip(points @ axis, 0.0, l_crit)
    nearest = s[:, None] * axis
    offset = points - nearest
    dist = np.hypot(offset[:, 0], offset[:, 1])
    d = dist - r_crit
    inside = d <= 0.0
    safe_dist = np.where(dist > 0.0, dist, 1.0)
    normal = offset / safe_dist[:, None]
    start = nearest + r_crit * normal  # on the critical boundary

    exits = np.stack(
        [
            _disc_exit(start, normal, np.zeros(2), r_out),
            _disc_exit(start, normal, l_out * axis, r_out),
            _slab_exit(start @ axis, start @ perp, normal @ axis, normal @ perp, l_out, r_out),
        ]
    )
    d0 = np.nanmax(np.where(np.isnan(exits), -np.inf, exits), axis=0)  # the outline along the normal
    with np.errstate(divide="ignore", invalid="ignore"):
        x = np.where(d0 > 0.0, d / d0, np.inf)
    p = np.where(x < 1.0, shape(np.clip(x, 0.0, 1.0), prf.shape), 0.0)
    return np.where(inside, 1.0, p)  # eq. 2-11


def radial_directions(points: np.ndarray) -> np.ndarray:
    """Unit vectors from each point towards the robot centre (Fig. 2-6 a)."""
    points = np.atleast_2d(np.asarray(points, dtype=float))
    norm = np.hypot(points[:, 0], points[:, 1])
    return np.where(norm[:, None] > 0.0, -points / np.where(norm > 0.0, norm, 1.0)[:, None], 0.0)


def _limit_norm(vec: np.ndarray, limit: float = 1.0) -> np.ndarray:
    norm = float(np.hypot(vec[0], vec[1]))
    return vec * (limit / norm) if norm > limit else vec


def aggregate(risk_vectors: np.ndarray, how: str) -> np.ndarray:
    """One risk vector from per-sonar ones (section 2-3-1, "Summing multiple obstacles").

    max_min: per axis, the largest positive plus the largest negative
    component; every result is limited to length one.
    """
    rv = np.atleast_2d(np.asarray(risk_vectors, dtype=float))
    if rv.shape[0] == 0:
        return np.zeros(2)
    if how == "sum":
        out = rv.sum(axis=0)
    elif how == "mean":
        out = rv.mean(axis=0)
    elif how == "max_min":
        out = np.maximum(rv.max(axis=0), 0.0) + np.minimum(rv.min(axis=0), 0.0)
    else:
        raise ValueError(f"unknown PRF aggregation {how!r}")
    return _limit_norm(out)


def prf_force(points: np.ndarray, velocity: np.ndarray, prf: PrfConfig) -> tuple[np.ndarray, float]:
    """The repulsive force F_s = P * psi (section 2-3-1).

    Returns the 2-D force vector in the robot frame (for a 2-DoF channel) and
    the scalar haptic force: the component opposing the heading, in [0, psi].
    """
    points = np.atleast_2d(np.asarray(points, dtype=float)).reshape(-1, 2)
    vectors = risk(points, velocity, prf)[:, None] * radial_directions(points)
    total = aggregate(vectors, prf.aggregation)
    force_vec = prf.psi * total
    return force_vec + 0.0, float(prf.psi * np.clip(-total[0], 0.0, 1.0)) + 0.0  # + 0.0: no -0.0
