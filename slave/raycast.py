"""Ray casting against the static map (capsule walls, circles).

pymunk's `segment_query_first` costs ~4 us of Python wrapper per ray, and the
sonar ring casts 80 rays a tick; `cast_reference` casts them all at once with numpy,
and `cast` runs the compiled kernel of the same loops (slave/fast.py) when there is one.
The reference's parity with pymunk's queries is a test (tests/slave/test_raycast.py),
and so is the kernel's with the reference (tests/slave/test_fast.py).
"""

from __future__ import annotations

import numpy as np

from telehaptic.common.maps import MapSpec

from .fast import KERNELS


class StaticScene:
    """The map's surfaces as capsules: segment A-B with radius r (a circle has A = B)."""

    def __init__(self, spec: MapSpec, boundary_radius_m: float) -> None:
        w, h = spec.size_m
        r = boundary_radius_m
        caps = [
            ((-r, -r), (w + r, -r), r),
            ((w + r, -r), (w + r, h + r), r),
            ((w + r, h + r), (-r, h + r), r),
            ((-r, h + r), (-r, -r), r),
        ]
        caps += [(wall.start, wall.end, wall.thickness_m / 2.0) for wall in spec.walls]
        caps += [(c.center, c.center, c.radius_m) for c in spec.circles]
        self.a = np.array([c[0] for c in caps], dtype=float)  # (S, 2)
        self.b = np.array([c[1] for c in caps], dtype=float)
        self.r = np.array([c[2] for c in caps], dtype=float)
        ab = self.b - self.a
        self.length = np.hypot(ab[:, 0], ab[:, 1])
        safe = np.where(self.length > 0.0, self.length, 1.0)
        self.u = ab / safe[:, None]  # along the segment
        self.n = np.stack([-self.u[:, 1], self.u[:, 0]], axis=1)  # its normal

    def cast(self, origins: np.ndarray, dirs: np.ndarray, max_range_m: float) -> np.ndarray:
        """Distance along each unit ray (R x 2) to the first surface, capped at max range.
        A ray that starts inside a surface reads 0 (as pymunk does)."""
        if KERNELS is None:
            return self.cast_reference(origins, dirs, max_range_m)
        out = np.empty(origins.shape[0])
        args = (self.a, self.b, self.r, self.length, self.u, self.n)
        KERNELS.cast(np.ascontiguousarray(origins), np.ascontiguousarray(dirs), *args, max_range_m, out)
        return out

    def cast_reference(self, origins: np.ndarray, dirs: np.ndarray, max_range_m: float) -> np.ndarray:
        """`cast` in numpy: the specification the compiled kernel is held to."""
        ox, oy = origins[:, :1], origins[:, 1:]  # (R, 1): rays down, shapes across
        dx, dy = dirs[:, :1], dirs[:, 1:]
        r, r2 = self.r[None], (self.r**2)[None]
        best = np.full((origins.shape[0], self.r.size), np.inf)
        with np.errstate(invalid="ignore", divide="ignore"):
            for end in (self.a, self.b):  # the two end caps
                wx, wy = ox - end[None, :, 0], oy - end[None, :, 1]
                bq = wx * dx + wy * dy
                c = wx * wx + wy * wy - r2
                disc = bq * bq - c
                t = -bq - np.sqrt(disc)
                t = np.where(c <= 0.0, 0.0, np.where((disc >= 0.0) & (t >= 0.0), t, np.inf))
                np.minimum(best, t, out=best)
            ux, uy, nx, ny = (v[None] for v in (self.u[:, 0], self.u[:, 1], self.n[:, 0], self.n[:, 1]))
            length = self.length[None]
            has_side = length > 0.0
            rx, ry = ox - self.a[None, :, 0], oy - self.a[None, :, 1]
            along = rx * ux + ry * uy
            across = rx * nx + ry * ny
            inside = has_side & (np.abs(across) <= r) & (along >= 0.0) & (along <= length)
            best[inside] = 0.0
            d_across = dx * nx + dy * ny
            d_along = dx * ux + dy * uy
            for side in (-1.0, 1.0):  # the two flat sides
                t = (side * r - across) / d_across
                k = along + t * d_along
                ok = has_side & (t >= 0.0) & (k >= 0.0) & (k <= length) & np.isfinite(t)
                np.minimum(best, np.where(ok, t, np.inf), out=best)
        return np.minimum(best.min(axis=1), max_range_m)
