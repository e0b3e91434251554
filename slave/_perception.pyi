# The compiled kernels of slave/_perception.pyx (slave/fast.py loads them)
import numpy as np

KERNELS_VERSION: int

def cast(
    origins: np.ndarray,
    dirs: np.ndarray,
    a: np.ndarray,
    b: np.ndarray,
    r: np.ndarray,
    length: np.ndarray,
    u: np.ndarray,
    n: np.ndarray,
    max_range_m: float,
    out: np.ndarray,
) -> None: ...
def update_grid(
    cells: np.ndarray,
    out: np.ndarray,
    sensor_xy: np.ndarray,
    sensor_dir: np.ndarray,
    ranges_m: np.ndarray,
    max_range_m: float,
    origin_x: float,
    origin_y: float,
    cell_m: float,
    decrement: int,
    increment: int,
    certainty_max: int,
    marks: np.ndarray,
    touched: np.ndarray,
) -> None: ...
def window_polar(
    cells: np.ndarray,
    origin_x: float,
    origin_y: float,
    cell_m: float,
    x_m: float,
    y_m: float,
    reach_m: float,
    certainty_max: float,
    magnitude_a: float,
    magnitude_b: float,
    r_rs_m: float,
    by_max: bool,
    xy: np.ndarray,
    certainty: np.ndarray,
    dist_m: np.ndarray,
    beta_rad: np.ndarray,
    polar: np.ndarray,
    covered: np.ndarray,
) -> int: ...
def turning_limits(
    xy: np.ndarray,
    certainty: np.ndarray,
    beta_rad: np.ndarray,
    x_m: float,
    y_m: float,
    theta_rad: float,
    sin_theta: float,
    cos_theta: float,
    turn_radius_m: float,
    reach2: float,
    min_certainty: float,
) -> tuple[float, float]: ...
def median_columns(rows: np.ndarray, out: np.ndarray) -> None: ...
def force_from_polar(
    polar: np.ndarray, theta_rad: float, half_width_rad: float, tau_low: float, m_ref: float
) -> tuple[float, int]: ...
def masked_histogram(binary: np.ndarray, theta_rad: float, lo: float, hi: float, out: np.ndarray) -> None: ...
def prf_total(
    points: np.ndarray,
    ax: float,
    ay: float,
    l_crit: float,
    l_out: float,
    r_crit: float,
    r_out: float,
    r_out2: float,
    shape: int,
    aggregation: int,
) -> tuple[float, float]: ...
