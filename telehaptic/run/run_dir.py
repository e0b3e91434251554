"""`run`'s folders: one per session, named by its start time, and `latest` pointing at the
newest."""

from __future__ import annotations

import os
from datetime import datetime
from pathlib import Path

from telehaptic.common.errors import ConfigError


def new_run_dir(root: Path) -> Path:
    """root/<timestamp>/, new; root/latest then points at it (point_latest)."""
    stamp = datetime.now().strftime("%Y%m%d-%H%M%S")
    for n in range(100):
        d = root / (stamp if n == 0 else f"{stamp}-{n}")
        try:
            d.mkdir(parents=True)
        except FileExistsError:
            continue
        point_latest(root, d)
        return d
    raise ConfigError(f"{root}: cannot make a run folder")


LATEST = "latest"


def point_latest(root: Path, run_dir: Path) -> None:
    """root/latest, a relative symbolic link, now points at run_dir (swapped in one rename, so a
    reader sees the old run or the new, never none). A `latest` that is not a link is the
    user's own and is left alone."""
    link = root / LATEST
    if link.exists() and not link.is_symlink():
        return
    tmp = root / f".{LATEST}-{os.getpid()}"
    tmp.unlink(missing_ok=True)
    try:
        tmp.symlink_to(run_dir.name)
        os.replace(tmp, link)
    except OSError:  # a file system without links: the run folder is named in the output anyway
        tmp.unlink(missing_ok=True)


def saved_in(root: Path, run_dir: Path) -> str:
    """The run's last line: where its files are, and `latest` when it points there."""
    link = root / LATEST
    also = f" (also {link})" if link.is_symlink() and link.resolve() == run_dir.resolve() else ""
    return f"  saved in {run_dir}{also}\n"
