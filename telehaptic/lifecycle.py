"""Processes that end with the one that started them.

`telehaptic run` starts its slave, relay and master, `experiment --jobs N` its
workers. Were the parent killed (SIGKILL, an OOM kill), the children would run
on: the relay indefinitely. Each child asks the kernel for a signal when its
parent dies (Linux's PR_SET_PDEATHSIG); a child whose parent is already gone
by then ends at once. On other systems this is a no-op.
"""

from __future__ import annotations

import ctypes
import os
import signal
import sys

DIE_WITH = "TELEHAPTIC_DIE_WITH"  # the parent's pid, in a child's environment
_PR_SET_PDEATHSIG = 1


def die_with_parent(parent_pid: int, sig: int = signal.SIGTERM) -> None:
    """Have the kernel send `sig` to this process when `parent_pid` (its parent) dies."""
    if not sys.platform.startswith("linux"):
        return
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(_PR_SET_PDEATHSIG, int(sig), 0, 0, 0)
    except (OSError, AttributeError):
        return
    if os.getppid() != parent_pid:  # it died before we asked
        os.kill(os.getpid(), sig)


def die_with_parent_from_env() -> None:
    """In a child started with DIE_WITH in its environment (roles under `run`)."""
    value = os.environ.get(DIE_WITH, "")
    if value.isdigit():
        die_with_parent(int(value))


def child_env(env: dict[str, str] | None = None) -> dict[str, str]:
    """The environment of a child that must end with this process."""
    return {**(os.environ if env is None else env), DIE_WITH: str(os.getpid())}


def end_with_this_process() -> None:
    """A `preexec_fn` for a child that is not ours (the Rerun viewer): the kernel's signal
    when its parent dies survives the exec."""
    if sys.platform.startswith("linux"):
        try:
            ctypes.CDLL(None, use_errno=True).prctl(_PR_SET_PDEATHSIG, int(signal.SIGTERM), 0, 0, 0)
        except (OSError, AttributeError):
            pass
