"""Vectorised ray casting against the static map (capsule walls, circles).

pymunk's `segment_query_first` costs ~4 us of Python wrapper per ray, and the
sonar ring casts 80 rays a tick; this casts them all at once with numpy. Its
parity with pymunk's queries is a test (tests/slave/test_raycast.py).
"""

from __future__ import annotations

import numpy as np

from telehaptic.common.maps import MapSpec


class StaticScene:
    """The map's surfaces as capsules: segment A-B with radius r (a circle has A = B)."""

    def __init__(self, spec: MapSpec, boundary_radius_m: float) -> None:
        w, h = spec.size_m
        r = boundary_radius_m
        caps = [((-r, -r), (w + r, -r), r), ((w + r, -r), (w + r, h + r), r),
                ((w + r, h + r), (-r, h + r), r), ((-r, h + r), (-r, -r), r)]
        caps += [(wall.start, wall.end, wall.thickness_m / 2.0) for wall in spec.walls]
        caps += [(c.center, c.center, c.radius_m) for c in spec.circles]
        self.a = np.array([c[0] for c in caps], dtype=float)            # (S, 2)
        self.b = np.array([c[1] for c in caps], dtype=float)
        self.r = np.array([c[2] for c in caps], dtype=float)
        ab = self.b - self.a
        self.length = np.hypot(ab[:, 0], ab[:, 1])
        safe = np.where(self.length > 0.0, self.length, 1.0)
        self.u = ab / safe[:, None]                                     # along the segment
        self.n = np.stack([-self.u[:, 1], self.u[:, 0]], axis=1)        # its normal

    def cast(self, origins: np.ndarray, dirs: np.ndarray, max_range_m: float) -> np.ndarray:
        """Distance along each unit ray (R x 2) to the first surface, capped at max range.
        A ray that starts inside a surface reads 0 (as pymunk does)."""
        o = origins[:, None, :]                                         # (R, 1, 2)
        d = dirs[:, None, :]
        best = np.full((origins.shape[0], self.a.shape[0]), np.inf)
        r2 = self.r**2
        with np.errstate(invalid="ignore", divide="ignore"):
            for end in (self.a, self.b):                                # the two end caps
                w = o - end[None]
                bq = np.sum(w * d, axis=2)
                c = np.sum(w * w, axis=2) - r2[None]
                disc = bq * bq - c
                t = -bq - np.sqrt(disc)
                t = np.where(c <= 0.0, 0.0, np.where((disc >= 0.0) & (t >= 0.0), t, np.inf))
                best = np.minimum(best, t)
            has_side = self.length > 0.0
            rel = o - self.a[None]
            along = np.sum(rel * self.u[None], axis=2)
            across = np.sum(rel * self.n[None], axis=2)
            inside = has_side[None] & (np.abs(across) <= self.r[None]) & (along >= 0) & (along <= self.length[None])
            best = np.where(inside, 0.0, best)
            d_across = np.sum(d * self.n[None], axis=2)
            d_along = np.sum(d * self.u[None], axis=2)
            for side in (-1.0, 1.0):                                    # the two flat sides
                t = (side * self.r[None] - across) / d_across
                k = along + t * d_along
                ok = has_side[None] & (t >= 0.0) & (k >= 0.0) & (k <= self.length[None]) & np.isfinite(t)
                best = np.minimum(best, np.where(ok, t, np.inf))
        return np.minimum(best.min(axis=1), max_range_m)
