"""The compiled perception (slave/_perception.pyx) against its numpy reference: the ray
cast, the certainty grid's update and the window's polar histogram, and the PRF force, on
random scenes and poses, a whole session alike on both, and a session without the extension, which runs on
the reference and says so once."""

import dataclasses
import json
import math
import os
import shutil
import subprocess
import sys

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from telehaptic.common import prf, sonar, vfh
from telehaptic.common.maps import Circle, MapSpec, Wall
from telehaptic.slave import fast
from telehaptic.slave.raycast import StaticScene

TOLERANCE = 1e-12
MODULE = "telehaptic.slave._perception"
compiled = pytest.mark.skipif(fast.KERNELS is None, reason=f"no compiled perception: {fast.WHY_REFERENCE}")


def test_the_kernels_are_compiled_where_there_is_a_c_compiler():
    """Without this the parity tests below would skip: an install that lost its
    extension (a build setting, a package left out) fails here."""
    if shutil.which("cc") is None or os.environ.get(fast.REFERENCE_ENV) == "reference":
        pytest.skip("no C compiler, or the reference asked for")
    assert fast.KERNELS is not None, fast.WHY_REFERENCE
    assert fast.VFH_KERNELS is not vfh.REFERENCE and fast.perception_notice() is None


def _scene(seed: int) -> StaticScene:
    rng = np.random.default_rng(seed)
    walls = tuple(
        Wall(tuple(rng.uniform(0.0, 10.0, 2)), tuple(rng.uniform(0.0, 10.0, 2)), float(rng.uniform(0.01, 0.4)))
        for _ in range(int(rng.integers(0, 8)))
    )
    circles = tuple(
        Circle(tuple(rng.uniform(0.0, 10.0, 2)), float(rng.uniform(0.02, 1.0))) for _ in range(int(rng.integers(0, 8)))
    )
    spec = MapSpec("random", (10.0, 10.0), (1.0, 1.0, 0.0), (9.0, 9.0, 0.3), walls, circles)
    return StaticScene(spec, 0.05)


@compiled
@settings(max_examples=60, deadline=None)
@given(st.integers(0, 2**32 - 1), st.floats(0.1, 8.0))
def test_the_ray_cast_is_the_reference(seed, max_range_m):
    scene, rng = _scene(seed), np.random.default_rng(seed + 1)
    n = 200
    origins = rng.uniform(-1.0, 11.0, (n, 2))
    angles = rng.uniform(-math.pi, math.pi, n)
    angles[:8] = [0.0, math.pi / 2, math.pi, -math.pi / 2, math.pi / 4, 0.0, 0.0, 0.0]  # along the axes
    dirs = np.stack([np.cos(angles), np.sin(angles)], axis=1)
    ours, reference = scene.cast(origins, dirs, max_range_m), scene.cast_reference(origins, dirs, max_range_m)
    np.testing.assert_allclose(ours, reference, rtol=0.0, atol=TOLERANCE)
    assert (reference < max_range_m).any() or scene.r.size == 4  # hits, not only misses


def _grid(rng: np.random.Generator, cfg, occupied: float) -> vfh.Grid:
    grid = vfh.empty_grid(10.0, 10.0, cfg.cell_size_m)
    cells = rng.integers(1, cfg.certainty_max + 1, grid.cells.shape).astype(np.uint8)
    cells[rng.random(grid.cells.shape) > occupied] = 0
    return vfh.Grid(cells, grid.origin_m, grid.cell_size_m)


@compiled
@settings(max_examples=60, deadline=None)
@given(st.integers(0, 2**32 - 1), st.floats(0.0, 0.5), st.sampled_from(["max", "sum"]))
def test_the_grid_update_the_polar_histogram_and_the_turning_limits_are_the_reference(cfg, seed, occupied, histogram):
    rng = np.random.default_rng(seed)
    vcfg = dataclasses.replace(cfg.vfh, histogram=histogram)
    grid = _grid(rng, vcfg, occupied)
    sensor_xy = rng.uniform(-1.0, 11.0, (16, 2))
    heading = rng.uniform(-4.0, 4.0, 16)
    sensor_dir = np.stack([np.cos(heading), np.sin(heading)], axis=1)
    ranges = rng.uniform(-0.5, 3.5, 16)  # below 0 and beyond the range too: both clip them
    updated = vfh.update_grid(grid, sensor_xy, sensor_dir, ranges, 3.0, vcfg)
    ours = fast.VFH_KERNELS.update_grid(grid, sensor_xy, sensor_dir, ranges, 3.0, vcfg)
    np.testing.assert_array_equal(ours.cells, updated.cells)
    assert not np.array_equal(updated.cells, grid.cells) or not (ranges < 3.0).any()
    x_m, y_m = rng.uniform(-1.0, 11.0, 2)
    cells, polar = vfh.window_polar(updated, x_m, y_m, vcfg, 0.4)
    ours_cells, ours_polar = fast.VFH_KERNELS.window_polar(updated, x_m, y_m, vcfg, 0.4)
    for name in ("xy", "certainty", "dist_m", "beta_rad"):
        np.testing.assert_allclose(getattr(ours_cells, name), getattr(cells, name), rtol=0.0, atol=TOLERANCE)
    np.testing.assert_allclose(ours_polar, polar, rtol=0.0, atol=TOLERANCE)
    theta_rad, turn_radius_m = rng.uniform(-7.0, 7.0), rng.uniform(0.0, 2.0)
    limits = vfh.turning_limits(cells, x_m, y_m, theta_rad, turn_radius_m, 0.4, vcfg.mask_certainty_min)
    ours_limits = fast.VFH_KERNELS.turning_limits(
        cells, x_m, y_m, theta_rad, turn_radius_m, 0.4, vcfg.mask_certainty_min
    )
    np.testing.assert_allclose(ours_limits, limits, rtol=0.0, atol=TOLERANCE)


@compiled
@settings(max_examples=80, deadline=None)
@given(st.integers(0, 2**32 - 1), st.integers(1, 7), st.floats(-7.0, 7.0), st.sampled_from([8, 36, 72, 90]))
def test_the_median_the_mask_and_the_force_are_the_reference(cfg, seed, window, theta_rad, n_sectors):
    rng = np.random.default_rng(seed)
    history: tuple = ()
    for _ in range(window + 2):  # fewer readings than the window first, then a full one
        ranges = rng.uniform(0.0, 3.0, 16)
        ranges[rng.random(16) < 0.3] = 3.0  # ties
        ours, _ = sonar.median_filter(history, ranges, window, fast.COLUMN_MEDIAN)
        reference, history = sonar.median_filter(history, ranges, window)
        np.testing.assert_allclose(ours, reference, rtol=0.0, atol=TOLERANCE)
    binary = (rng.random(n_sectors) < 0.4).astype(np.uint8)
    phi_r, phi_l = theta_rad - rng.uniform(0.0, math.pi), theta_rad + rng.uniform(0.0, math.pi)
    masked = vfh.masked_histogram(binary, theta_rad, phi_r, phi_l)
    np.testing.assert_array_equal(fast.VFH_KERNELS.masked_histogram(binary, theta_rad, phi_r, phi_l), masked)
    polar = rng.uniform(0.0, 1.5, n_sectors) * (rng.random(n_sectors) < 0.5)
    vcfg = dataclasses.replace(cfg.vfh, sector_deg=360.0 / n_sectors)
    force = vfh.force_from_polar(polar, theta_rad, vcfg, 0.4)
    np.testing.assert_allclose(
        fast.VFH_KERNELS.force_from_polar(polar, theta_rad, vcfg, 0.4), force, rtol=0.0, atol=TOLERANCE
    )


@compiled
@settings(max_examples=80, deadline=None)
@given(
    st.integers(0, 2**32 - 1),
    st.integers(0, 16),
    st.sampled_from(["linear", "cosine", "shifted_cosine"]),
    st.sampled_from(["max_min", "sum", "mean"]),
    st.sampled_from([0.0, 0.05, 0.4, 1.2]),
)
def test_the_prf_force_is_the_reference(cfg, seed, n_points, shape, aggregation, speed_mps):
    """Points beside, ahead of, behind and inside the regions (eq. 2-9 to 2-14), at rest
    and moving: along the heading, as the slave asks, and in any direction."""
    rng = np.random.default_rng(seed)
    pcfg = dataclasses.replace(cfg.prf, shape=shape, aggregation=aggregation)
    points = rng.uniform(-2.5, 2.5, (n_points, 2)) * rng.choice([0.2, 1.0], (n_points, 1))
    heading = rng.uniform(-math.pi, math.pi)
    for velocity in (np.array([speed_mps, 0.0]), speed_mps * np.array([math.cos(heading), math.sin(heading)])):
        ours_vec, ours = fast.PRF_FORCE(points, velocity, pcfg)
        reference_vec, reference = prf.prf_force(points, velocity, pcfg)
        np.testing.assert_allclose(ours_vec, reference_vec, rtol=0.0, atol=TOLERANCE)
        assert ours == pytest.approx(reference, abs=TOLERANCE)


def _sim(*args: str, env: dict[str, str] | None = None, code: str | None = None) -> subprocess.CompletedProcess:
    main = "from telehaptic.cli.main import main; sys.exit(main())"
    cmd = [sys.executable, "-c", f"import sys; {code or 'pass'}; {main}", "sim", *args, "--json", "-"]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=120, env={**os.environ, **(env or {})})


@compiled
@pytest.mark.parametrize("where", [("map2", "vfh", "0.2"), ("map3", "prf", "0")])
def test_a_session_is_the_same_on_the_compiled_perception_and_the_reference(where):
    args = ("--map", where[0], "--algorithm", where[1], "--noise", where[2], "--delay-ms", "200")
    args += ("--deadband", "relative:0.2", "--seed", "3")
    ours, reference = _sim(*args), _sim(*args, env={fast.REFERENCE_ENV: "reference"})
    assert ours.returncode == 0 and reference.returncode == 0, (ours.stderr, reference.stderr)
    assert json.loads(ours.stdout) == json.loads(reference.stdout)
    assert json.loads(ours.stdout)["reached_goal"]
    assert "numpy reference" not in ours.stderr and reference.stderr.count("numpy reference") == 1


@pytest.mark.parametrize(
    "extension, why",
    [
        ("None", "the compiled extension is not installed"),  # an import of it raises ImportError
        ("__import__('types').ModuleType('stale')", "the compiled extension is of another version"),
    ],
)
def test_without_the_extension_a_session_runs_on_the_reference_and_says_so_once(extension, why):
    """As an install without a C compiler has it (the module cannot be imported), or one
    whose extension an earlier checkout built (its kernels take other arguments)."""
    r = _sim("--map", "map2", "--algorithm", "vfh", "--time-limit", "5", code=f"sys.modules['{MODULE}'] = {extension}")
    assert r.returncode == 0, r.stderr
    said = [line for line in r.stderr.splitlines() if "numpy reference" in line]
    assert len(said) == 1 and why in said[0], r.stderr
    assert json.loads(r.stdout)["map"] == "map2"
