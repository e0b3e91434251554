"""A test's configuration: the shipped one with some keys of one section changed."""

import dataclasses
from typing import Any

from telehaptic.common.config import Config


def replace_section(cfg: Config, section: str, **changes: Any) -> Config:
    """A config with some keys of one section changed."""
    return dataclasses.replace(cfg, **{section: dataclasses.replace(getattr(cfg, section), **changes)})
