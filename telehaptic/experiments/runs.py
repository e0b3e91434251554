"""One run of a grid, in whatever process runs it: this one, a local worker or a Dask
worker (telehaptic.experiments.executors)."""

from __future__ import annotations

from typing import Any

from telehaptic.configfile import load_config
from telehaptic.drivers.sim import run_sim
from telehaptic.experiments.experiment_file import Task
from telehaptic.maps_io import load_map
from telehaptic.session import SessionOptions

_CACHE: dict[Any, Any] = {}


def run_task(task: Task) -> dict[str, Any]:
    """Run one grid cell's seed in this process (config and maps cached)."""

    opts = SessionOptions(**dict(task.options))
    cfg = _CACHE.get(("cfg", opts.profile, task.overrides))
    if cfg is None:
        cfg = _CACHE[("cfg", opts.profile, task.overrides)] = load_config(
            overrides=task.overrides, profile=opts.profile
        )
    spec = _CACHE.get(("map", opts.map))
    if spec is None:
        spec = _CACHE[("map", opts.map)] = load_map(opts.map, cfg.robot.body_radius_m)
    return run_sim(opts, cfg, spec)


def safe_run(task: Task) -> dict[str, Any]:
    try:
        return {"key": task.key, "set": task.set_name, "summary": run_task(task)}
    except Exception as exc:  # noqa: BLE001 - a failing run is recorded, the grid goes on
        return {
            "key": task.key,
            "set": task.set_name,
            "options": dict(task.options),
            "error": f"{type(exc).__name__}: {exc}",
        }
