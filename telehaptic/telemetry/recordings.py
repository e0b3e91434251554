"""The session recording of `telehaptic run`: the two roles' files merged into one."""

from __future__ import annotations

import os
import subprocess
from pathlib import Path

from telehaptic.chatter import SAY
from telehaptic.telemetry.viewer import rerun_executable


def merge_recordings(run_dir: Path) -> Path | None:
    """session.rrd: the slave's and the master's recordings (each logs the channel its
    node observes: forward on the slave, backward on the master), merged with
    `rerun rrd merge`. Once merged, the parts are removed (session.rrd holds all of
    them); when the merge fails they stay, and the message says where."""

    parts = [run_dir / f"{r}.rrd" for r in ("slave", "master") if (run_dir / f"{r}.rrd").is_file()]
    if not parts:
        SAY.warning(f"telehaptic run: no recording was written (see the logs in {run_dir})")
        return None
    target = run_dir / "session.rrd"
    tmp = run_dir / ".session.rrd.tmp"
    try:
        done = subprocess.run(
            [rerun_executable(), "rrd", "merge", *map(str, parts), "-o", str(tmp)],
            capture_output=True,
            text=True,
            timeout=300,
        )
        if done.returncode != 0 or not tmp.is_file():
            raise RuntimeError(done.stderr.strip().splitlines()[-1] if done.stderr.strip() else "rrd merge failed")
        os.replace(tmp, target)
        for part in parts:
            part.unlink(missing_ok=True)
        return target
    except Exception as exc:  # noqa: BLE001 - a telemetry failure is reported once; the session's data stays
        tmp.unlink(missing_ok=True)
        SAY.warning(f"telehaptic run: could not merge the recordings ({exc}); the roles' files are in {run_dir}")
        return None
