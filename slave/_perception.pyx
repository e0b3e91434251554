# cython: language_level=3, boundscheck=False, wraparound=False, initializedcheck=False, cdivision=True
"""The slave's perception at compiled speed: the kernels of slave/fast.py.

Each kernel is the numpy reference beside it (named in its docstring) written as loops,
with the same operations in the same order, so that it gives the same doubles (the
extension is built with -ffp-contract=off: no fused multiply-add). The tests hold each to
its reference on random scenes (tests/slave/test_fast.py). cdivision: a ray parallel to a
wall divides by zero and gives an infinite or NaN t, which the reference refuses too.
"""

# slave/fast.py loads only the build of these kernels it was written for (one left by an
# earlier checkout's editable install is refused, not called with other arguments)
KERNELS_VERSION = 2

from libc.math cimport INFINITY, M_PI, asin, atan2, ceil, cos, fabs, floor, fmod, hypot, isfinite, sqrt


def cast(
    const double[:, ::1] origins,
    const double[:, ::1] dirs,
    const double[:, ::1] a,
    const double[:, ::1] b,
    const double[::1] r,
    const double[::1] length,
    const double[:, ::1] u,
    const double[:, ::1] n,
    double max_range_m,
    double[::1] out,
):
    """slave.raycast.StaticScene.cast_reference: the distance along each unit ray to the
    first capsule (0 from inside one), capped at max_range_m, into `out`."""
    cdef Py_ssize_t i, s, e
    cdef double ox, oy, dx, dy, best, t, ex, ey, wx, wy, bq, c, disc
    cdef double rx, ry, along, across, d_across, d_along, side, k
    for i in range(origins.shape[0]):
        ox, oy, dx, dy = origins[i, 0], origins[i, 1], dirs[i, 0], dirs[i, 1]
        best = INFINITY
        for s in range(r.shape[0]):
            for e in range(2):  # the two end caps
                if e == 0:
                    ex, ey = a[s, 0], a[s, 1]
                else:
                    ex, ey = b[s, 0], b[s, 1]
                wx, wy = ox - ex, oy - ey
                bq = wx * dx + wy * dy
                c = wx * wx + wy * wy - r[s] * r[s]
                disc = bq * bq - c
                if c <= 0.0:
                    t = 0.0
                elif disc >= 0.0:
                    t = -bq - sqrt(disc)
                    if not t >= 0.0:
                        t = INFINITY
                else:
                    t = INFINITY
                if t < best:
                    best = t
            if not length[s] > 0.0:
                continue
            rx, ry = ox - a[s, 0], oy - a[s, 1]
            along = rx * u[s, 0] + ry * u[s, 1]
            across = rx * n[s, 0] + ry * n[s, 1]
            if fabs(across) <= r[s] and along >= 0.0 and along <= length[s]:
                best = 0.0
            d_across = dx * n[s, 0] + dy * n[s, 1]
            d_along = dx * u[s, 0] + dy * u[s, 1]
            for side in (-1.0, 1.0):  # the two flat sides
                t = (side * r[s] - across) / d_across
                k = along + t * d_along
                if t >= 0.0 and k >= 0.0 and k <= length[s] and isfinite(t) and t < best:
                    best = t
        out[i] = best if best < max_range_m else max_range_m


cdef inline Py_ssize_t _mark(
    unsigned char[::1] marks, Py_ssize_t[::1] touched, Py_ssize_t n_touched, double px, double py,
    double origin_x, double origin_y, double cell_m, Py_ssize_t nx, Py_ssize_t ny, unsigned char mark,
):
    """Mark the cell of the point (px, py), if it is in the grid (1: free, 2: hit), noting it
    the first time; returns how many cells are noted."""
    cdef Py_ssize_t ix = <Py_ssize_t>floor((px - origin_x) / cell_m)
    cdef Py_ssize_t iy = <Py_ssize_t>floor((py - origin_y) / cell_m)
    if 0 <= ix < nx and 0 <= iy < ny:
        if marks[iy * nx + ix] == 0:
            touched[n_touched] = iy * nx + ix
            n_touched += 1
        marks[iy * nx + ix] |= mark
    return n_touched


def update_grid(
    const unsigned char[:, ::1] cells,
    unsigned char[:, ::1] out,
    const double[:, ::1] sensor_xy,
    const double[:, ::1] sensor_dir,
    const double[::1] ranges_m,
    double max_range_m,
    double origin_x,
    double origin_y,
    double cell_m,
    int decrement,
    int increment,
    int certainty_max,
    unsigned char[::1] marks,
    Py_ssize_t[::1] touched,
):
    """telehaptic.common.vfh.update_grid into `out` (a copy of `cells`): each
    reading's samples before its hit lower their cell (mark 1), the hit raises its own
    (mark 2, which wins); `marks` (zero) and `touched` (each cell noted once), both of
    ny * nx, are scratch."""
    cdef Py_ssize_t ny = cells.shape[0], nx = cells.shape[1]
    cdef double step = cell_m / 2.0, rng, t
    cdef Py_ssize_t n_samples = <Py_ssize_t>ceil(max_range_m / step) + 1
    cdef Py_ssize_t i, j, ix, iy, cell, n_touched = 0
    cdef int value
    out[:, :] = cells
    for i in range(ranges_m.shape[0]):
        rng = ranges_m[i]
        if rng < 0.0:  # np.clip(ranges, 0, max range)
            rng = 0.0
        if rng > max_range_m:
            rng = max_range_m
        for j in range(n_samples):
            t = j * step
            if not t < rng - cell_m * 0.5:
                break  # t grows: no later sample is before the hit
            n_touched = _mark(
                marks, touched, n_touched, sensor_xy[i, 0] + sensor_dir[i, 0] * t,
                sensor_xy[i, 1] + sensor_dir[i, 1] * t, origin_x, origin_y, cell_m, nx, ny, 1,
            )
        if rng < max_range_m:
            n_touched = _mark(
                marks, touched, n_touched, sensor_xy[i, 0] + sensor_dir[i, 0] * rng,
                sensor_xy[i, 1] + sensor_dir[i, 1] * rng, origin_x, origin_y, cell_m, nx, ny, 2,
            )
    for j in range(n_touched):
        cell = touched[j]
        iy, ix = cell // nx, cell % nx
        value = out[iy, ix]
        value = value + increment if marks[cell] & 2 else value - decrement
        out[iy, ix] = <unsigned char>(0 if value < 0 else (certainty_max if value > certainty_max else value))
        marks[cell] = 0


cdef inline double _wrap_pi(double angle):
    """(angle + pi) % 2 pi - pi as numpy's remainder computes it (fmod, then the divisor's sign)."""
    cdef double m = fmod(angle + M_PI, 2.0 * M_PI)
    if m < 0.0:
        m += 2.0 * M_PI
    elif m == 0.0:
        m = 0.0  # +0.0 where fmod gave -0.0: numpy takes the divisor's sign
    return m - M_PI


def window_polar(
    const unsigned char[:, ::1] cells,
    double origin_x,
    double origin_y,
    double cell_m,
    double x_m,
    double y_m,
    double reach_m,
    double certainty_max,
    double magnitude_a,
    double magnitude_b,
    double r_rs_m,
    bint by_max,
    double[:, ::1] xy,
    double[::1] certainty,
    double[::1] dist_m,
    double[::1] beta_rad,
    double[::1] polar,
    int[::1] covered,
):
    """telehaptic.common.vfh.window_polar: the active window's occupied cells
    into xy, certainty, dist_m and beta_rad (room for the window's cells), and the polar
    histogram into `polar`; returns the number of cells."""
    cdef Py_ssize_t ny = cells.shape[0], nx = cells.shape[1], n = polar.shape[0]
    cdef Py_ssize_t x0 = <Py_ssize_t>floor(((x_m - reach_m) - origin_x) / cell_m)
    cdef Py_ssize_t y0 = <Py_ssize_t>floor(((y_m - reach_m) - origin_y) / cell_m)
    cdef Py_ssize_t x1 = <Py_ssize_t>floor(((x_m + reach_m) - origin_x) / cell_m)
    cdef Py_ssize_t y1 = <Py_ssize_t>floor(((y_m + reach_m) - origin_y) / cell_m)
    cdef Py_ssize_t ix, iy, j, k, first, last, count = 0
    cdef double cx, cy, dx, dy, d, c, m, gamma, ratio, alpha = 2.0 * M_PI / n
    x0, y0 = max(x0, 0), max(y0, 0)
    x1, y1 = min(x1, nx - 1), min(y1, ny - 1)
    for k in range(n):
        polar[k] = 0.0
    if x1 < x0 or y1 < y0:
        return 0
    for iy in range(y0, y1 + 1):  # row-major, as np.nonzero
        for ix in range(x0, x1 + 1):
            if cells[iy, ix] == 0:
                continue
            cx = origin_x + (ix + 0.5) * cell_m
            cy = origin_y + (iy + 0.5) * cell_m
            dx, dy = cx - x_m, cy - y_m
            d = hypot(dx, dy)
            if not d <= reach_m:
                continue
            xy[count, 0], xy[count, 1] = cx, cy
            certainty[count], dist_m[count], beta_rad[count] = cells[iy, ix], d, atan2(dy, dx)  # eq. 2-15
            count += 1
    if count == 0:
        return 0
    for k in range(n):
        polar[k] = -INFINITY if by_max else 0.0
        covered[k] = 0
    for ix in range(count):  # eq. 2-19 ... 2-21, cell by cell as the reference sums them
        c = certainty[ix] / certainty_max
        d = dist_m[ix]
        m = c * c * (magnitude_a - magnitude_b * (d * d))  # eq. 2-16
        ratio = r_rs_m / (d if d > 1e-12 else 1e-12) if d > 0.0 else 1.0
        gamma = asin(0.0 if ratio < 0.0 else (1.0 if ratio > 1.0 else ratio))  # eq. 2-18
        # the sectors that may lie within gamma of beta, a sector wider each way; the
        # reference's test (eq. 2-20) decides each of them
        first = <Py_ssize_t>floor((beta_rad[ix] - gamma) / alpha) - 2
        last = <Py_ssize_t>ceil((beta_rad[ix] + gamma) / alpha) + 2
        if last - first + 1 >= n:
            first, last = 0, n - 1
        for j in range(first, last + 1):
            k = j % n
            if k < 0:
                k += n
            if fabs(_wrap_pi(k * alpha - beta_rad[ix])) <= gamma + 1e-12:  # eq. 2-20
                covered[k] += 1
                if by_max:
                    polar[k] = m if m > polar[k] else polar[k]
                else:
                    polar[k] = polar[k] + m
    for k in range(n):  # a sector some cell does not cover has that cell's 0 in its max
        if by_max and covered[k] < count and polar[k] < 0.0:
            polar[k] = 0.0
    return count


def turning_limits(
    const double[:, ::1] xy,
    const double[::1] certainty,
    const double[::1] beta_rad,
    double x_m,
    double y_m,
    double theta_rad,
    double sin_theta,
    double cos_theta,
    double turn_radius_m,
    double reach2,
    double min_certainty,
):
    """telehaptic.common.vfh.turning_limits: (phi_r, phi_l) of eq. 2-23 ... 2-25; the
    heading's sine and cosine and reach2 = (r + r_{r+s})^2 are Python's, as the reference's."""
    cdef Py_ssize_t i, any_cell = 0, any_right = 0, any_left = 0
    cdef double cr_x = x_m + turn_radius_m * sin_theta, cr_y = y_m - turn_radius_m * cos_theta  # eq. 2-23
    cdef double cl_x = x_m - turn_radius_m * sin_theta, cl_y = y_m + turn_radius_m * cos_theta
    cdef double dev, ex, ey, d2_r, d2_l, dev_r = -M_PI, dev_l = M_PI
    for i in range(certainty.shape[0]):
        if not certainty[i] >= min_certainty:
            continue
        any_cell = 1
        dev = _wrap_pi(beta_rad[i] - theta_rad)  # left of theta > 0
        ex, ey = xy[i, 0] - cr_x, xy[i, 1] - cr_y
        d2_r = ex * ex + ey * ey  # eq. 2-24
        ex, ey = xy[i, 0] - cl_x, xy[i, 1] - cl_y
        d2_l = ex * ex + ey * ey
        if dev <= 0.0 and d2_r < reach2:  # eq. 2-25
            dev_r = dev if not any_right or dev > dev_r else dev_r
            any_right = 1
        if dev >= 0.0 and d2_l < reach2:
            dev_l = dev if not any_left or dev < dev_l else dev_l
            any_left = 1
    if not any_cell:
        return theta_rad - M_PI, theta_rad + M_PI
    return theta_rad + dev_r, theta_rad + dev_l


def median_columns(const double[:, ::1] rows, double[::1] out):
    """np.median(rows, axis=0) for a few rows (telehaptic.common.sonar.median_filter): the
    middle of each sorted column, or the mean of the two middles, (a + b) / 2, as numpy's."""
    cdef Py_ssize_t n = rows.shape[0], i, j, k
    cdef double column[64]
    cdef double v
    if n > 64:
        raise ValueError(f"median_columns: {n} rows, at most 64")
    for j in range(rows.shape[1]):
        for i in range(n):  # insertion sort: a handful of rows
            v = rows[i, j]
            k = i
            while k > 0 and column[k - 1] > v:
                column[k] = column[k - 1]
                k -= 1
            column[k] = v
        out[j] = column[n // 2] if n % 2 == 1 else (column[n // 2 - 1] + column[n // 2]) / 2.0


def force_from_polar(const double[::1] polar, double theta_rad, double half_width_rad, double tau_low, double m_ref):
    """telehaptic.common.vfh.force_from_polar before psi: (level, k_best) of eq. 3-6, or
    (-1, -1) when no sector lies within the half width (the reference returns 0 then)."""
    cdef Py_ssize_t n = polar.shape[0], k, k_best = -1
    cdef double alpha = 2.0 * M_PI / n, level
    for k in range(n):
        if fabs(_wrap_pi(k * alpha - theta_rad)) <= half_width_rad + 1e-9:
            if k_best < 0 or polar[k] > polar[k_best]:  # np.argmax: the first of the largest
                k_best = k
    if k_best < 0:
        return -1.0, -1
    level = (polar[k_best] - tau_low) / (m_ref - tau_low)
    return (0.0 if level < 0.0 else (1.0 if level > 1.0 else level)), k_best


def masked_histogram(const unsigned char[::1] binary, double theta_rad, double lo, double hi, unsigned char[::1] out):
    """telehaptic.common.vfh.masked_histogram, eq. 2-26, with its bounds lo and hi (the
    reference's angle_diff of phi_r and phi_l from theta, made one-sided) given."""
    cdef Py_ssize_t n = binary.shape[0], k
    cdef double alpha = 2.0 * M_PI / n, dev
    for k in range(n):
        dev = _wrap_pi(k * alpha - theta_rad)
        out[k] = 0 if binary[k] == 0 and dev > lo and dev < hi else 1


cdef inline double _clip(double v, double lo, double hi):
    v = v if v >= lo else lo  # np.clip: minimum(maximum(v, lo), hi), numpy's comparisons
    return v if v <= hi else hi


cdef inline double _disc_exit(double bx, double by, double nx, double ny, double cx, double cy, double r2):
    """telehaptic.common.prf._disc_exit for one point (-INFINITY where the reference's is NaN:
    its d0 takes NaN as -inf). Comparisons here and below are numpy's maximum and minimum
    (a >= b ? a : b), so that even a zero's sign is the reference's."""
    cdef double wx = bx - cx, wy = by - cy
    cdef double wn = wx * nx + wy * ny
    cdef double disc = wn * wn - (wx * wx + wy * wy) + r2
    return -wn + sqrt(disc) if disc >= 0.0 else -INFINITY


cdef inline void _slab_axis(double pos, double dirn, double lo, double hi, double* t_lo, double* t_hi):
    """One axis of telehaptic.common.prf._slab_exit: narrow [t_lo, t_hi] to where lo <= pos + t dirn <= hi."""
    cdef double t1, t2, near, far
    if fabs(dirn) < 1e-12:
        if lo <= pos <= hi:
            near, far = -INFINITY, INFINITY
        else:
            near, far = INFINITY, -INFINITY
    else:
        t1 = (lo - pos) / dirn
        t2 = (hi - pos) / dirn
        near = t1 if t1 <= t2 else t2
        far = t1 if t1 >= t2 else t2
    t_lo[0] = t_lo[0] if t_lo[0] >= near else near
    t_hi[0] = t_hi[0] if t_hi[0] <= far else far


cdef inline double _slab_exit(double b_a, double b_e, double n_a, double n_e, double length, double half_width):
    """telehaptic.common.prf._slab_exit for one point (-INFINITY where the reference's is NaN)."""
    cdef double t_lo = -INFINITY, t_hi = INFINITY
    _slab_axis(b_a, n_a, 0.0, length, &t_lo, &t_hi)
    _slab_axis(b_e, n_e, -half_width, half_width, &t_lo, &t_hi)
    return t_hi if t_lo <= t_hi and t_hi >= 0.0 else -INFINITY


cdef double _risk(
    double px, double py, double ax, double ay, double l_crit, double l_out, double r_crit, double r_out,
    double r_out2, int shape,
):
    """telehaptic.common.prf.risk for one point: eq. 2-11 with the shape of eq. 2-12/13/14
    (shape 0, 1, 2). The velocity axis is (ax, ay), its normal (-ay, ax)."""
    cdef double s = _clip(px * ax + py * ay, 0.0, l_crit)
    cdef double nearest_x = s * ax, nearest_y = s * ay
    cdef double off_x = px - nearest_x, off_y = py - nearest_y
    cdef double dist = hypot(off_x, off_y)
    cdef double d = dist - r_crit
    if d <= 0.0:
        return 1.0  # inside the critical region
    cdef double safe = dist if dist > 0.0 else 1.0
    cdef double nx = off_x / safe, ny = off_y / safe
    cdef double bx = nearest_x + r_crit * nx, by = nearest_y + r_crit * ny
    cdef double perp_x = -ay, perp_y = ax
    cdef double d0 = _disc_exit(bx, by, nx, ny, 0.0, 0.0, r_out2)
    cdef double e = _disc_exit(bx, by, nx, ny, l_out * ax, l_out * ay, r_out2)
    d0 = d0 if d0 >= e else e
    e = _slab_exit(bx * ax + by * ay, bx * perp_x + by * perp_y, nx * ax + ny * ay, nx * perp_x + ny * perp_y,
                   l_out, r_out)
    d0 = d0 if d0 >= e else e
    cdef double x = d / d0 if d0 > 0.0 else INFINITY
    if not x < 1.0:
        return 0.0
    x = _clip(x, 0.0, 1.0)
    if shape == 0:
        return 1.0 - x  # eq. 2-12
    if shape == 1:
        return 0.5 * cos(x * M_PI) + 0.5  # eq. 2-13
    return cos(x * M_PI / 2.0 + M_PI / 2.0) + 1.0  # eq. 2-14


def prf_total(
    const double[:, ::1] points,
    double ax,
    double ay,
    double l_crit,
    double l_out,
    double r_crit,
    double r_out,
    double r_out2,
    int shape,
    int aggregation,
):
    """telehaptic.common.prf.aggregate of the risk vectors of prf_force, before psi: the
    aggregation (0 max_min, 1 sum, 2 mean) of P(p, v) times each point's radial direction
    (Fig. 2-6 a), limited to length one. Returns (x, y)."""
    cdef Py_ssize_t n = points.shape[0], i
    cdef double px, py, norm, p, vx, vy, sx = 0.0, sy = 0.0, hi_x = 0.0, hi_y = 0.0, lo_x = 0.0, lo_y = 0.0
    if n == 0:
        return 0.0, 0.0
    for i in range(n):
        px, py = points[i, 0], points[i, 1]
        norm = hypot(px, py)
        p = _risk(px, py, ax, ay, l_crit, l_out, r_crit, r_out, r_out2, shape)
        if norm > 0.0:
            vx, vy = p * (-px / norm), p * (-py / norm)
        else:
            vx, vy = p * 0.0, p * 0.0
        if i == 0:
            sx, sy, hi_x, hi_y, lo_x, lo_y = vx, vy, vx, vy, vx, vy
        else:
            sx, sy = sx + vx, sy + vy  # numpy's sum over axis 0: row after row
            hi_x, hi_y = (hi_x if hi_x >= vx else vx), (hi_y if hi_y >= vy else vy)
            lo_x, lo_y = (lo_x if lo_x <= vx else vx), (lo_y if lo_y <= vy else vy)
    if aggregation == 0:
        sx = (hi_x if hi_x >= 0.0 else 0.0) + (lo_x if lo_x <= 0.0 else 0.0)
        sy = (hi_y if hi_y >= 0.0 else 0.0) + (lo_y if lo_y <= 0.0 else 0.0)
    elif aggregation == 2:
        sx, sy = sx / n, sy / n
    norm = hypot(sx, sy)
    if norm > 1.0:
        sx, sy = sx * (1.0 / norm), sy * (1.0 / norm)
    return sx, sy
