"""The image's entry point: `telehaptic ARGS` as the owner of the report folder, or `dask
ARGS` (`dask scheduler`, `dask worker`: a sweep's cluster, docs/sweeps.md) the same way, so
that a cluster's processes can read the pairing's files `telehaptic pair --dask` wrote there.

A container writes its reports into a folder of the host (compose bind-mounts
`./runs/compose` at /runs). Started as root (the image's default), the command runs
as the user and group that own /runs, so that the files on the host are that user's
and the folder is writable (as uid 10001 the roles could not write a folder the host
user made). Without /runs, or when the engine was told
`--user`, it runs as the user it was given (the image's `teleop` when that is root
and there is no /runs). Nothing here runs outside a container.
"""

from __future__ import annotations

import os
import sys

REPORTS = os.environ.get("TELEHAPTIC_REPORTS_DIR", "/runs")
IMAGE_USER = (10001, 10001)  # teleop, made in the Dockerfile


def run_as(reports: str = REPORTS, uid: int | None = None) -> tuple[int, int] | None:
    """(uid, gid) to become, or None to stay who we are (`uid`: ours, for tests)."""
    if (os.getuid() if uid is None else uid) != 0:
        return None
    try:
        st = os.stat(reports)
    except OSError:
        return IMAGE_USER
    return st.st_uid, st.st_gid


def main() -> None:
    who = run_as()
    if who is not None and who != (os.getuid(), os.getgid()):
        uid, gid = who
        os.setgroups([])
        os.setgid(gid)
        os.setuid(uid)
        if uid != IMAGE_USER[0]:
            os.environ["HOME"] = "/tmp"  # a host user has no home in the image
    os.execvp(*program(sys.argv[1:]))


def program(args: list[str]) -> tuple[str, list[str]]:
    """What the container runs for its arguments: `dask` and its own, else `telehaptic`."""
    if args[:1] == ["dask"]:
        return "dask", args
    return "telehaptic", ["telehaptic", *args]


if __name__ == "__main__":
    main()
