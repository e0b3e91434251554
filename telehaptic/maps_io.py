"""Finding and reading map files (`--map NAME_OR_FILE`)."""

from __future__ import annotations

from pathlib import Path

from telehaptic.common.errors import ConfigError
from telehaptic.common.maps import MapSpec, map_from_dict
from telehaptic.configfile import read_toml, shipped_or_file

SHIPPED = ("map1", "map2", "map3")


def map_path(name_or_file: str) -> Path:
    """A shipped map by name (map1, map2, map3, or a variant under config/maps such as
    map1_wide or corridor/w2.5), else a file."""
    path = shipped_or_file("maps", name_or_file)
    if path is not None:
        return path
    raise ConfigError(f"--map {name_or_file}: not a shipped map ({', '.join(SHIPPED)}, ...) nor an existing file")


def load_map(name_or_file: str, robot_radius_m: float) -> MapSpec:
    path = map_path(name_or_file)
    return map_from_dict(read_toml(path), str(path), robot_radius_m)
