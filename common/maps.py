"""Map description (docs/contract.md "Map file") as frozen dataclasses, validated from a dict.

The rectangle [0, w] x [0, h] is walled; walls are thick segments, circles
the thesis's spheres (section 4-1-3). `map_from_dict` refuses a map a run
could not start on, with one line naming the problem.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from .config_dict import suggest
from .errors import ConfigError

# A map the simulator can tick at 1 kHz: the VFH+ grid of a 500 m side at 0.1 m is 25 M
# cells (25 MB); 2 000 shapes cost a 16-sonar ray cast ~1 ms (a 1e6 m map wanted 90 TiB,
# 100 000 circles 8 s a tick)
MAX_SIDE_M = 500.0
MAX_SHAPES = 2000


@dataclass(frozen=True)
class Wall:
    start: tuple[float, float]
    end: tuple[float, float]
    thickness_m: float


@dataclass(frozen=True)
class Circle:
    center: tuple[float, float]
    radius_m: float


@dataclass(frozen=True)
class MapSpec:
    name: str
    size_m: tuple[float, float]
    start: tuple[float, float, float]  # x, y in m, theta in deg
    goal: tuple[float, float, float]  # x, y, radius in m
    walls: tuple[Wall, ...] = ()
    circles: tuple[Circle, ...] = ()

    @property
    def start_theta_rad(self) -> float:
        return math.radians(self.start[2])


def point_segment_distance(p: tuple[float, float], a: tuple[float, float], b: tuple[float, float]) -> float:
    ax, ay = a
    dx, dy = b[0] - ax, b[1] - ay
    length2 = dx * dx + dy * dy
    t = 0.0 if length2 == 0.0 else max(0.0, min(1.0, ((p[0] - ax) * dx + (p[1] - ay) * dy) / length2))
    return math.hypot(p[0] - (ax + t * dx), p[1] - (ay + t * dy))


def clearance(spec: MapSpec, p: tuple[float, float]) -> float:
    """Distance from a point to the nearest wall, circle or boundary surface (< 0 inside)."""
    w, h = spec.size_m
    d = min(p[0], p[1], w - p[0], h - p[1])
    for wall in spec.walls:
        d = min(d, point_segment_distance(p, wall.start, wall.end) - wall.thickness_m / 2.0)
    for c in spec.circles:
        d = min(d, math.hypot(p[0] - c.center[0], p[1] - c.center[1]) - c.radius_m)
    return d


def _number(obj: Any, where: str, source: str, positive: bool = False) -> float:
    if isinstance(obj, bool) or not isinstance(obj, (int, float)) or not math.isfinite(obj):
        raise ConfigError(f"{source}: {where} = {obj!r}: must be a finite number")
    if positive and obj <= 0:
        raise ConfigError(f"{source}: {where} = {obj!r}: must be > 0")
    return float(obj)


def _pair(obj: Any, where: str, source: str) -> tuple[float, float]:
    if not isinstance(obj, (list, tuple)) or len(obj) != 2:
        raise ConfigError(f"{source}: {where} = {obj!r}: must be a list of two numbers [x, y]")
    return (_number(obj[0], f"{where}[0]", source), _number(obj[1], f"{where}[1]", source))


def _table(
    obj: Any, where: str, source: str, required: tuple[str, ...], optional: tuple[str, ...] = ()
) -> Mapping[str, Any]:
    if not isinstance(obj, Mapping):
        raise ConfigError(f"{source}: {where} must be a table")
    for key in obj:
        if key not in required + optional:
            raise ConfigError(f"{source}: unknown key '{where}.{key}'{suggest(key, list(required + optional))}")
    for key in required:
        if key not in obj:
            raise ConfigError(f"{source}: missing key '{where}.{key}'")
    return obj


def map_from_dict(data: Mapping[str, Any], source: str, robot_radius_m: float) -> MapSpec:
    """Validate a map; the robot (a circle of `robot_radius_m`) must fit at the start."""
    top = _table(data, "map", source, ("name", "size_m", "start", "goal"), ("walls", "circles"))
    name = top["name"]
    if not isinstance(name, str) or not name:
        raise ConfigError(f"{source}: name must be a non-empty string")
    size = _pair(top["size_m"], "size_m", source)
    if not (0 < size[0] <= MAX_SIDE_M and 0 < size[1] <= MAX_SIDE_M):
        raise ConfigError(f"{source}: size_m = {list(size)}: each side must be in (0, {MAX_SIDE_M:g}] m")
    st = _table(top["start"], "start", source, ("x", "y", "theta_deg"))
    start = (
        _number(st["x"], "start.x", source),
        _number(st["y"], "start.y", source),
        _number(st["theta_deg"], "start.theta_deg", source),
    )
    gt = _table(top["goal"], "goal", source, ("x", "y", "radius_m"))
    goal = (
        _number(gt["x"], "goal.x", source),
        _number(gt["y"], "goal.y", source),
        _number(gt["radius_m"], "goal.radius_m", source, positive=True),
    )
    shapes = len(_list(top.get("walls", []), "walls", source)) + len(_list(top.get("circles", []), "circles", source))
    if shapes > MAX_SHAPES:
        raise ConfigError(
            f"{source}: {shapes} walls and circles: at most {MAX_SHAPES} (each sonar ray meets every one)"
        )
    walls = []
    for i, w in enumerate(_list(top.get("walls", []), "walls", source)):
        t = _table(w, f"walls[{i}]", source, ("from", "to", "thickness_m"))
        a, b = _pair(t["from"], f"walls[{i}].from", source), _pair(t["to"], f"walls[{i}].to", source)
        if a == b:
            raise ConfigError(f"{source}: walls[{i}]: 'from' and 'to' are the same point")
        walls.append(Wall(a, b, _number(t["thickness_m"], f"walls[{i}].thickness_m", source, positive=True)))
    circles = []
    for i, c in enumerate(_list(top.get("circles", []), "circles", source)):
        t = _table(c, f"circles[{i}]", source, ("center", "radius_m"))
        circles.append(
            Circle(
                _pair(t["center"], f"circles[{i}].center", source),
                _number(t["radius_m"], f"circles[{i}].radius_m", source, positive=True),
            )
        )
    spec = MapSpec(name, size, start, goal, tuple(walls), tuple(circles))
    for what, (x, y) in (("start", start[:2]), ("goal", goal[:2])):
        if not (0.0 < x < size[0] and 0.0 < y < size[1]):
            raise ConfigError(
                f"{source}: {what} ({x:g}, {y:g}) is outside the world [0, {size[0]:g}] x [0, {size[1]:g}]"
            )
    if clearance(spec, goal[:2]) <= 0.0:
        raise ConfigError(f"{source}: goal ({goal[0]:g}, {goal[1]:g}) is inside an obstacle")
    if clearance(spec, start[:2]) <= robot_radius_m:
        raise ConfigError(
            f"{source}: start ({start[0]:g}, {start[1]:g}) leaves no room for the robot "
            f"(radius {robot_radius_m:g} m) clear of the walls and obstacles"
        )
    return spec


def _list(obj: Any, where: str, source: str) -> list:
    if not isinstance(obj, list):
        raise ConfigError(f"{source}: {where} must be an array of tables ([[{where}]])")
    return obj
