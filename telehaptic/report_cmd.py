"""`telehaptic report SLAVE.json [MASTER.json [NETEM.json]]`: the summary and table that `run`
prints, from the reports of roles started by hand (issue 17 finding 1: on two machines
nothing joined them). The session options are the roles' own (the same --config, --map,
--deadband ...): the summary names the session as they ran it."""

from __future__ import annotations

import json
import sys
from typing import Any

from telehaptic.common.errors import ConfigError

MAX_REPORT_BYTES = 4 << 20  # a role's report is a few kB


def _report(path: str, role: str) -> dict[str, Any]:
    """A role's report; ConfigError, one line, for anything else (regular files only, bounded)."""
    import os
    import stat

    try:
        if not stat.S_ISREG(os.stat(path).st_mode):
            raise ConfigError(f"{path}: not a regular file")
        with open(path, "rb") as fh:
            data = fh.read(MAX_REPORT_BYTES + 1)
    except FileNotFoundError:
        raise ConfigError(f"{path}: no such file") from None
    except OSError as exc:
        raise ConfigError(f"{path}: cannot read ({exc.strerror})") from None
    try:
        report = json.loads(data) if len(data) <= MAX_REPORT_BYTES else None
    except (json.JSONDecodeError, UnicodeDecodeError, RecursionError):
        report = None
    if not isinstance(report, dict) or report.get("role") != role or (role != "netem" and "time_s" not in report):
        raise ConfigError(f"{path}: not a {role}'s report (`telehaptic {role} --report FILE` writes one)")
    return report


def cmd_report(args: Any) -> int:
    from telehaptic.merge import merge_reports
    from telehaptic.session import session_from_args
    from telehaptic.summary import summary_table

    if not 1 <= len(args.reports) <= 3:
        raise ConfigError("report: give SLAVE.json, then MASTER.json and NETEM.json if you have them")
    cfg, opts, _ = session_from_args(args, distributed=True)
    roles = ("slave", "master", "netem")
    found = [_report(path, role) for path, role in zip(args.reports, roles, strict=False)]
    slave, master, relay = (found + [None, None])[:3]
    assert slave is not None
    summary = merge_reports(cfg, opts, slave, master, relay)
    if args.json:
        from telehaptic.files import write_atomically

        write_atomically(args.json, json.dumps(summary, indent=2) + "\n")
    if args.json != "-":
        sys.stdout.write(summary_table(summary))
        if master is None:
            sys.stdout.write("  (no master report: its side of the summary is empty)\n")
    return 0
