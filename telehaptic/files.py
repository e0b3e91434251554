"""Result files: written whole or not at all, readable by others; read back leniently."""

from __future__ import annotations

import json
import os
import sys
import tempfile
from pathlib import Path
from typing import Any

from telehaptic.common.errors import TelehapticError


class UsageError(TelehapticError):
    """Bad command-line usage or an unwritable output (exit status 2)."""


def write_atomically(path: str, text: str) -> None:
    """Write a whole file or nothing: a temporary beside it, then a rename. The file
    gets the usual permissions (0666 less the umask), not mkstemp's 0600."""
    if path == "-":
        sys.stdout.write(text)
        return
    target = Path(path)
    try:
        target.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=target.parent, prefix=f".{target.name}.", suffix=".tmp")
        umask = os.umask(0)
        os.umask(umask)
        os.fchmod(fd, 0o666 & ~umask)
        with os.fdopen(fd, "w") as fh:
            fh.write(text)
        os.replace(tmp, target)
    except OSError as exc:
        raise UsageError(f"cannot write {path}: {exc.strerror}") from None


def load_report(path: Path) -> dict[str, Any] | None:
    """A role's report (JSON), or None when it is missing or torn."""
    try:
        return json.loads(path.read_text())
    except (OSError, json.JSONDecodeError):
        return None
