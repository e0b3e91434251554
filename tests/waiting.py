"""Waiting for a state instead of a fixed time: a test polls for what it needs (a file, a
port, a count) until a deadline, so that it is as quick as the machine and no quicker."""

import json
import os
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any


def wait_until(ready: Callable[[], Any], timeout_s: float, what: str, every_s: float = 0.05) -> Any:
    """`ready()`'s first true value, polled every `every_s`; AssertionError naming `what` past the deadline."""
    deadline = time.monotonic() + timeout_s
    while True:
        got = ready()
        if got:
            return got
        if time.monotonic() > deadline:
            raise AssertionError(f"not within {timeout_s:g} s: {what}")
        time.sleep(every_s)


def read_json(path: Path) -> Any:
    """The JSON a process rewrites (atomically) while it runs; None while there is none yet."""
    try:
        return json.loads(path.read_text())
    except (OSError, ValueError):
        return None


def under_way(progress: Path, t_s: float, v_mps: float = 0.05, timeout_s: float = 90.0) -> dict:
    """The slave's progress file (`run`'s run folder/progress.json, or the slave's
    --progress-file) once the session's clock passed `t_s` with the robot faster than
    `v_mps`: what a fixed sleep of "the roles start, the robot is under way" waited for.
    The file is rewritten once a second: `t_s` is met to within a second."""
    if progress.is_dir():
        progress = progress / "progress.json"

    def moving() -> dict | None:
        now = read_json(progress)
        return now if now is not None and now["t_s"] >= t_s and now["v_mps"] > v_mps else None

    return wait_until(moving, timeout_s, f"the robot under way {t_s:g} s into the session ({progress})")


def process_state(pid: int) -> str:
    """The process's state letter from /proc (R, S, T stopped, ...), "Z" once it has ended:
    a zombie only waits for its parent to reap it, and a reaped one is gone."""
    try:
        with open(f"/proc/{pid}/stat") as fh:
            return fh.read().rsplit(")", 1)[1].split()[0]
    except FileNotFoundError:
        return "Z"


def children(parent: int) -> list[int]:
    """The processes whose parent is `parent` (the others' may come and go meanwhile)."""
    out = []
    for p in filter(str.isdigit, os.listdir("/proc")):
        try:
            with open(f"/proc/{p}/stat") as fh:
                if fh.read().rsplit(")", 1)[1].split()[1] == str(parent):
                    out.append(int(p))
        except OSError:
            continue
    return out
