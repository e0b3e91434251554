"""The command line turned into the wings' typed options: below the edge nothing sees
argparse's namespace. Each function reads the flags of one kind of command."""

from __future__ import annotations

import argparse
import dataclasses
from typing import TYPE_CHECKING

from telehaptic.session import ConfigSources, SessionOptions
from telehaptic.telemetry.viewer import ViewerOptions

if TYPE_CHECKING:
    from telehaptic.drivers.roles import RoleOptions
    from telehaptic.person.inputs import InputFiles
    from telehaptic.run.netem_role import NetemOptions
    from telehaptic.run.options import RunOptions


def config_sources(args: argparse.Namespace) -> ConfigSources:
    return ConfigSources(tuple(args.config), tuple(args.set))


def session_request(args: argparse.Namespace) -> SessionOptions:
    """The session the options ask for: its name (map, algorithm, seed, profile) and the
    dedicated options that set config keys (docs/contract.md "Session options")."""
    given = dedicated_options(args)
    return dataclasses.replace(given, map=args.map, algorithm=args.algorithm, seed=args.seed, profile=args.profile)


def dedicated_options(args: argparse.Namespace) -> SessionOptions:
    """--delay-ms, --jitter-ms, --loss, --deadband, --noise, --rate-hz, --time-limit,
    --operator (None: not given), on a session of the default name."""
    return SessionOptions(
        delay_ms=args.delay_ms,
        jitter_ms=args.jitter_ms,
        loss=args.loss,
        deadband=args.deadband,
        noise_m=args.noise,
        rate_hz=args.rate_hz,
        time_limit_s=args.time_limit,
        operator=getattr(args, "operator", None),
    )


def input_files(args: argparse.Namespace) -> InputFiles:
    from telehaptic.person.inputs import InputFiles  # the operator's wing: `report` needs none of it

    return InputFiles(getattr(args, "record_input", None), getattr(args, "replay_input", None))


def viewer_options(args: argparse.Namespace) -> ViewerOptions:
    return ViewerOptions(args.viewer, args.web, args.web_port, args.web_bind, args.web_grpc_port)


# The three below import their wing when called: a process loads only its own command's
# (the relay's process needs neither the nodes nor Zenoh; a role's, not `run`'s supervisor).


def role_options(role: str, args: argparse.Namespace) -> RoleOptions:
    from telehaptic.drivers.roles import RoleOptions

    return RoleOptions(
        role=role,
        listen=tuple(args.listen),
        connect=tuple(args.connect),
        session=args.session,
        report=args.report,
        rrd=args.rrd,
        viewer=args.viewer,
        recording_id=args.recording_id,
        verbosity=args.verbose - args.quiet,
        progress_file=getattr(args, "progress_file", None),
        inputs=input_files(args),
        pair=args.pair,
        insecure=args.insecure,
    )


def run_options(args: argparse.Namespace) -> RunOptions:
    from telehaptic.run.options import RunOptions

    return RunOptions(
        runs_dir=args.runs_dir,
        transport=args.transport,
        insecure=args.insecure,
        no_recording=args.no_recording,
        rrd=args.rrd,
        json=args.json,
        viewer=viewer_options(args),
        inputs=input_files(args),
    )


def netem_options(args: argparse.Namespace) -> NetemOptions:
    from telehaptic.run.netem_role import NetemOptions

    return NetemOptions(
        listen=tuple(args.listen),
        forward=tuple(args.forward),
        delay_ms=args.delay_ms,
        jitter_ms=args.jitter_ms,
        loss=args.loss,
        burst=args.burst,
        duplicate=args.duplicate,
        rate_bps=args.rate_bps,
        seed=args.seed,
        control=args.control,
        control_secret_file=args.control_secret_file,
        report=args.report,
        report_every_s=args.report_every_s,
        end_when_idle_s=args.end_when_idle_s,
    )
