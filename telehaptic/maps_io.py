"""Finding and reading map files (`--map NAME_OR_FILE`)."""

from __future__ import annotations

from pathlib import Path

from telehaptic.common.errors import ConfigError
from telehaptic.common.maps import MapSpec, map_from_dict
from telehaptic.configfile import data_path, read_toml

SHIPPED = ("map1", "map2", "map3")


def map_path(name_or_file: str) -> Path:
    if name_or_file in SHIPPED:
        return data_path("maps", f"{name_or_file}.toml")
    path = Path(name_or_file)
    if not path.exists():
        raise ConfigError(f"--map {name_or_file}: not a shipped map ({', '.join(SHIPPED)}) nor an existing file")
    return path


def load_map(name_or_file: str, robot_radius_m: float) -> MapSpec:
    path = map_path(name_or_file)
    return map_from_dict(read_toml(path), str(path), robot_radius_m)
