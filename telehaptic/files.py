"""Result files: written whole or not at all, readable by others; read back leniently."""

from __future__ import annotations

import json
import os
import shutil
import stat
import sys
import tempfile
from pathlib import Path
from typing import Any

from telehaptic.common.errors import TelehapticError


class UsageError(TelehapticError):
    """Bad command-line usage or an unwritable output (exit status 2)."""


def is_device(path: str | Path) -> bool:
    """A path that is a device, a FIFO or a socket (/dev/null, /dev/stdout, a named pipe):
    written in place. A rename onto it would replace it: as root, `--json /dev/null` made
    /dev/null a regular file, and tmux, whose daemon opens it, stopped working."""
    try:
        mode = os.stat(path).st_mode
    except OSError:
        return False
    return stat.S_ISCHR(mode) or stat.S_ISBLK(mode) or stat.S_ISFIFO(mode) or stat.S_ISSOCK(mode)


def copy_into(source: Path, device: str | Path) -> None:
    """A finished file's bytes into a device or pipe (is_device), the file then removed."""
    with open(source, "rb") as src, open(device, "wb") as dst:
        shutil.copyfileobj(src, dst)
    source.unlink(missing_ok=True)


def write_atomically(path: str, text: str) -> None:
    """Write a whole file or nothing: a temporary beside it, then a rename. The file
    gets the usual permissions (0666 less the umask), not mkstemp's 0600. A device or a
    pipe is written in place (is_device)."""
    if path == "-":
        sys.stdout.write(text)
        return
    if is_device(path):
        try:
            with open(path, "w") as fh:
                fh.write(text)
        except OSError as exc:
            raise UsageError(f"cannot write {path}: {exc.strerror}") from None
        return
    target = Path(path)
    tmp = None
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
        if tmp is not None:  # a full disk: no half-written temporary left behind
            Path(tmp).unlink(missing_ok=True)
        raise UsageError(f"cannot write {path}: {exc.strerror}") from None


def check_free_space(folder: Path, need_bytes: int, what: str, hint: str) -> None:
    """Refuse, in one line and before anything starts, to begin what would fill the disk
    that `folder` (or its nearest existing parent) is on (a full disk mid-session would lose the results)."""
    probe = folder
    while not probe.exists() and probe != probe.parent:
        probe = probe.parent
    try:
        st = os.statvfs(probe)
    except OSError:
        return  # nothing to measure: the write itself will say what is wrong
    free = st.f_bavail * st.f_frsize
    if free < need_bytes:
        raise UsageError(f"{folder}: {free / 1e6:.2f} MB free; {what} needs about {need_bytes / 1e6:g} MB: {hint}")


class AppendLog:
    """A JSON-lines file appended to record by record, never torn: each line goes in one
    write, is synced, and a write that fails (a full disk) is cut back off, so the file
    always ends with a whole line. A torn last line left by a crash mid-write is dropped
    when the file is opened (`dropped_bytes`), so that the next record does not glue onto it."""

    def __init__(self, path: Path) -> None:
        self.path = path
        try:
            self.fd = os.open(path, os.O_RDWR | os.O_CREAT | os.O_APPEND, 0o666)
            self.dropped_bytes = self._drop_torn_tail()
        except OSError as exc:
            raise UsageError(f"cannot write {path}: {exc.strerror}") from None

    def _drop_torn_tail(self) -> int:
        size = os.fstat(self.fd).st_size
        if size == 0:
            return 0
        tail = os.pread(self.fd, min(size, 1 << 20), max(0, size - (1 << 20)))
        if tail.endswith(b"\n"):
            return 0
        keep = size - len(tail) + tail.rfind(b"\n") + 1 if b"\n" in tail else 0
        os.ftruncate(self.fd, keep)
        return size - keep

    def append(self, line: str) -> None:
        data = (line.rstrip("\n") + "\n").encode()
        size = os.fstat(self.fd).st_size
        try:
            written = os.write(self.fd, data)
            if written != len(data):
                raise OSError(28, os.strerror(28))  # a short write: ENOSPC
            os.fsync(self.fd)
        except OSError as exc:
            os.ftruncate(self.fd, size)  # the file ends with the last whole record again
            raise UsageError(f"cannot write {self.path}: {exc.strerror}") from None

    def close(self) -> None:
        os.close(self.fd)


def load_report(path: Path) -> dict[str, Any] | None:
    """A role's report (JSON), or None when it is missing or torn."""
    try:
        return json.loads(path.read_text())
    except (OSError, json.JSONDecodeError):
        return None
