"""`telehaptic report SLAVE.json [MASTER.json [NETEM.json]]`: the summary and table that `run`
prints, from the reports of roles started by hand (on two machines, nothing else joins them).
The slave's report records the session's options and configuration: the summary names the
session as the roles ran it."""

from __future__ import annotations

import argparse
import json
import os
import stat
import sys
from pathlib import Path
from typing import Any

from telehaptic.cli.options import dedicated_options
from telehaptic.common.config import Config
from telehaptic.common.config_dict import config_to_dict
from telehaptic.common.errors import ConfigError
from telehaptic.configfile import DISTRIBUTED_LAYER, load_config, parse_override, read_toml
from telehaptic.files import write_atomically
from telehaptic.maps_io import load_map
from telehaptic.results.merge import merge_reports
from telehaptic.results.summary import summary_table
from telehaptic.session import SessionOptions, session_of_record

MAX_REPORT_BYTES = 4 << 20  # a role's report is a few kB


def _report(path: str, role: str) -> dict[str, Any]:
    """A role's report; ConfigError, one line, for anything else (regular files only, bounded)."""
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


def _other_session(args: argparse.Namespace, cfg: Config, opts: SessionOptions, slave: dict[str, Any]) -> str | None:
    """The first option given that names another session than the reports', as the words of
    one line (None: every option given agrees). Each is compared with what the reports say of
    it: the map, algorithm, seed and profile, and each config key an option, --set or --config
    file sets (options left out are not compared: the reports name their session)."""
    theirs = {"--algorithm": opts.algorithm, "--seed": opts.seed, "--profile": opts.profile, "--map": slave["map"]}
    given = {"--algorithm": args.algorithm, "--seed": args.seed, "--profile": args.profile, "--map": args.map}
    if args.map is not None:
        given["--map"] = load_map(args.map, cfg.robot.body_radius_m).name
    for flag, value in given.items():
        if value is not None and value != theirs[flag]:
            return f"{flag} {value}, but the reports' session ran {theirs[flag]}"
    options = dedicated_options(args).layers()
    layers = options + [(f"--set {t}", parse_override(t)) for t in args.set]
    layers += [(f"--config {f}", read_config(f)) for f in args.config]
    asked = config_to_dict(load_config(args.config, args.set, options, DISTRIBUTED_LAYER, args.profile or opts.profile))
    ran = config_to_dict(cfg)
    for source, body in layers:
        for section, keys in body.items():
            for key in keys:
                if asked[section][key] != ran[section][key]:
                    return (
                        f"{source} sets {section}.{key} = {asked[section][key]!r}, but the reports' session ran "
                        f"{ran[section][key]!r}"
                    )
    return None


def read_config(path: str) -> dict[str, Any]:
    return read_toml(Path(path))


def cmd_report(args: argparse.Namespace) -> int:
    """The summary of the session the reports name (the slave's report records its options and
    configuration). Session options, when given, must name that same session: a report cannot
    be mislabelled by them (one line, exit 2, when they differ)."""
    if not 1 <= len(args.reports) <= 3:
        raise ConfigError("report: give SLAVE.json, then MASTER.json and NETEM.json if you have them")
    roles = ("slave", "master", "netem")
    found = [_report(path, role) for path, role in zip(args.reports, roles, strict=False)]
    slave, master, relay = (found + [None, None])[:3]
    assert slave is not None
    cfg, opts, transport = session_of_record(slave.get("session"), args.reports[0])
    other = _other_session(args, cfg, opts, slave)
    if other is not None:
        raise ConfigError(f"report: {other}: leave it out, the reports name their session")
    summary = merge_reports(cfg, opts, slave, master, relay)
    summary["transport"] = transport
    if args.json:
        write_atomically(args.json, json.dumps(summary, indent=2) + "\n")
    if args.json != "-":
        sys.stdout.write(summary_table(summary))
        if master is None:
            sys.stdout.write("  (no master report: its side of the summary is empty)\n")
    return 0
