"""The P3-DX sonar ring (docs/design.md reference data) and range-to-point geometry."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

# (x mm, y mm, heading deg) of sonars 0 ... 15 in the robot frame (x forward, y left).
_RING_MM_DEG = (
    (69, 136, 90),
    (114, 119, 50),
    (148, 78, 30),
    (166, 27, 10),
    (166, -27, -10),
    (148, -78, -30),
    (114, -119, -50),
    (69, -136, -90),
    (-157, -136, -90),
    (-203, -119, -130),
    (-237, -78, -150),
    (-255, -27, -170),
    (-255, 27, 170),
    (-237, 78, 150),
    (-203, 119, 130),
    (-157, 136, 90),
)
N_SONARS = len(_RING_MM_DEG)
SONAR_XY_M = np.array([(x / 1000.0, y / 1000.0) for x, y, _ in _RING_MM_DEG])
SONAR_HEADING_RAD = np.radians([h for _, _, h in _RING_MM_DEG])
SONAR_DIR = np.stack([np.cos(SONAR_HEADING_RAD), np.sin(SONAR_HEADING_RAD)], axis=1)
FRONT = slice(0, 8)  # the sonars weighed by the gain vector K (section 4-1-6)
REAR = slice(8, 16)  # the rear half of the ring: sides and back, what a reversing robot runs into


def sonar_points(ranges_m: np.ndarray) -> np.ndarray:
    """Robot-frame points (16 x 2) at each sonar's range along its axis."""
    return SONAR_XY_M + SONAR_DIR * np.asarray(ranges_m, dtype=float)[:, None]


def to_world(points_robot: np.ndarray, x_m: float, y_m: float, phi_rad: float) -> np.ndarray:
    """Robot-frame points to the world frame: the rotation and shift of eq. 3-1."""
    c, s = np.cos(phi_rad), np.sin(phi_rad)
    rot = np.array([[c, -s], [s, c]])
    return points_robot @ rot.T + np.array([x_m, y_m])


def column_median(rows: np.ndarray) -> np.ndarray:
    """The median of each column of `rows` (one row a reading)."""
    return np.median(rows, axis=0)


def median_filter(
    history: tuple[np.ndarray, ...],
    ranges: np.ndarray,
    window: int,
    median: Callable[[np.ndarray], np.ndarray] = column_median,
) -> tuple[np.ndarray, tuple]:
    """Each sonar's median over its last `window` readings (sonar.median_window; 1 = raw),
    by `median` (the slave passes its compiled one, slave/fast.py). Returns the filtered
    ranges and the history to pass to the next call."""
    if window <= 1:
        return ranges, ()
    kept = (*history, np.asarray(ranges, dtype=float))[-window:]
    return median(np.stack(kept)), kept
