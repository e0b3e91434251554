"""What `run` leaves once its session has ended: the roles' reports merged into the run
summary (summary.json, --json, the table), the merged recording, and the exit status."""

from __future__ import annotations

import json
import shutil
import sys
from pathlib import Path
from typing import Any

from telehaptic.chatter import SAY
from telehaptic.common.config import Config
from telehaptic.common.outcome import ABORTED, QUIT_REASONS
from telehaptic.files import UsageError, load_report, write_atomically
from telehaptic.results.merge import merge_reports
from telehaptic.results.summary import summary_table
from telehaptic.run.options import RunOptions
from telehaptic.run.run_dir import saved_in
from telehaptic.session import SessionOptions
from telehaptic.telemetry.recordings import merge_recordings
from telehaptic.telemetry.viewer import Viewer, serve_until_interrupted


def _write_summary(summary: dict[str, Any], run_dir: Path, json_path: str | None) -> str | None:
    """summary.json in the run folder, and --json; what could not be written, or None."""
    text = json.dumps(summary, indent=2) + "\n"
    try:
        write_atomically(str(run_dir / "summary.json"), text)
        if json_path:
            write_atomically(json_path, text)
    except UsageError as exc:
        return str(exc)
    return None


def finish(
    run: RunOptions, cfg: Config, opts: SessionOptions, run_dir: Path, message: str | None, viewer: Viewer | None
) -> int:
    """The roles' reports merged into the summary (printed, written); the exit status."""
    slave_rep = load_report(run_dir / "slave.json")
    if slave_rep is None:
        why = f"{message}; " if message else ""
        SAY.error(f"telehaptic run: {why}the slave left no report; logs in {run_dir}")
        return 1
    summary = merge_reports(
        cfg, opts, slave_rep, load_report(run_dir / "master.json"), load_report(run_dir / "netem.json")
    )
    summary["transport"] = "tls" if cfg.security.tls else run.transport  # as configured
    summary["run_dir"] = str(run_dir)
    recording = None if run.no_recording else merge_recordings(run_dir)
    if recording is not None:
        summary["recording"] = str(recording)
        if run.rrd:
            try:
                shutil.copyfile(recording, run.rrd)
            except OSError as exc:
                SAY.warning(f"telehaptic run: could not copy the recording to {run.rrd}: {exc.strerror}")
    unwritten = _write_summary(summary, run_dir, run.json)
    if run.json != "-":
        sys.stdout.write(summary_table(summary))
        sys.stdout.write(saved_in(Path(run.runs_dir), run_dir))
    status = 0
    if unwritten:  # the disk filled during the session: the table above is what is kept
        SAY.error(f"telehaptic run: {unwritten}; the summary is the table above")
        status = 1
    quit_ = slave_rep["reason"] in QUIT_REASONS  # a person ended it, the robot stopped: a completed session
    if (slave_rep["outcome"] == ABORTED and not quit_) or message:
        SAY.warning(f"telehaptic run: {message or slave_rep['reason']}; the slave's data up to then is in {run_dir}")
        status = 130 if message == "interrupted" else 1
    if viewer is not None and viewer.web_url and message != "interrupted":
        serve_until_interrupted(viewer)
    elif viewer is not None:
        viewer.stop()
    return status
