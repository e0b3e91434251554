"""The simulating commands, run in this process, that hand their options to a wing: `sim` and
`experiment` (those that simulate nothing: telehaptic/cli/tools.py)."""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import json
import os
import secrets
import signal
import sys
import time
from functools import partial
from pathlib import Path
from typing import TYPE_CHECKING

from telehaptic.chatter import SAY
from telehaptic.cli.options import config_sources, input_files, session_request, viewer_options
from telehaptic.common.config import Config
from telehaptic.common.maps import MapSpec
from telehaptic.files import UsageError, write_atomically
from telehaptic.person.inputs import PEOPLE, check_terminal, console_for, replay_of
from telehaptic.person.keyboard import write_track
from telehaptic.session import SessionOptions, load_session
from telehaptic.telemetry.viewer import Viewer, open_viewer, serve_until_interrupted

if TYPE_CHECKING:
    from telehaptic.experiments.executors import Runner
    from telehaptic.telemetry.handoff import Telemetry


def _say_how_perception_runs() -> None:
    """One line when the compiled perception is not there (slave/fast.py)."""
    from telehaptic.slave.fast import perception_notice

    if (slower := perception_notice()) is not None:
        SAY.warning(f"telehaptic: {slower}")


def cmd_sim(args: argparse.Namespace) -> int:
    from telehaptic.drivers.sim import run_sim  # each command loads its wing: `config`, `--help` start fast
    from telehaptic.results.summary import summary_table

    inputs = input_files(args)
    request = dataclasses.replace(session_request(args), operator=inputs.operator(args.operator))
    cfg, opts, spec = load_session(request, config_sources(args), distributed=False)
    _say_how_perception_runs()
    person = cfg.operator.kind in PEOPLE
    if person and not args.realtime:
        raise UsageError(f"--operator {cfg.operator.kind}: a person drives on the wall clock: add --realtime")
    check_terminal(cfg.operator.kind)
    replay = replay_of(cfg.operator.kind, inputs)
    viewer = open_viewer(viewer_options(args))
    tel = _sim_telemetry(args.rrd, viewer, cfg, spec, opts, args.realtime)
    tracks: list = []
    if not person:  # Ctrl-C ends the session with its summary, also when SIGINT came ignored
        signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        console = console_for(cfg.operator.kind, cfg.operator.deadman_s) if person and args.realtime else None
        with console if console is not None else contextlib.nullcontext():
            summary = run_sim(
                opts,
                cfg,
                spec,
                telemetry=tel,
                realtime=args.realtime,
                console=console,
                replay=replay,
                recorded=tracks,
                interruptible=not person,
            )
    finally:
        if tel is not None:
            tel.close()
    if inputs.record and tracks:
        write_track(inputs.record, tracks[0])
    if args.json:
        write_atomically(args.json, json.dumps(summary, indent=2) + "\n")
    if args.json != "-":
        sys.stdout.write(summary_table(summary))
    if summary["end_reason"] == "interrupted":
        SAY.warning("telehaptic sim: interrupted; the summary is of the session up to then")
        return 130
    if viewer is not None and viewer.web_url:
        serve_until_interrupted(viewer)
    return 0


def _sim_telemetry(
    rrd: str | None, viewer: Viewer | None, cfg: Config, spec: MapSpec, opts: SessionOptions, realtime: bool
) -> Telemetry | None:
    """The simulated session's recording: to --rrd and/or the live viewer; None for neither.
    Faster than real time the session waits for its writer (a whole recording); in real time
    it never waits, as a role's loop."""
    if not rrd and viewer is None:
        return None
    from telehaptic.telemetry.handoff import SIM_TIME, Sinks, Telemetry  # Rerun loads in its writer

    sinks = Sinks(Path(rrd) if rrd else None, viewer.grpc_url if viewer else None)
    rid = f"sim-{spec.name}-{opts.algorithm}-seed{opts.seed}-{secrets.token_hex(3)}"
    return Telemetry(sinks, rid, "sim", cfg, spec, SIM_TIME, opts.algorithm, realtime=realtime)


def _cores() -> int:
    """The cores this process may run on (its affinity where the OS has one)."""
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1


def _runner(cluster: str | None, pair: str | None, jobs: int) -> Runner | None:
    """The scheduler's workers, this machine's `jobs` processes, or None: this process."""
    from telehaptic.experiments import executors

    if cluster:
        return executors.connect(cluster, pair)
    return executors.LocalRunner(jobs) if jobs > 1 else None


def cmd_experiment(args: argparse.Namespace) -> int:
    from telehaptic.experiments.experiment_file import experiment_path, load_experiment  # the wing, when run
    from telehaptic.experiments.grid import run_experiment, write_provenance
    from telehaptic.results.report import write_report

    if args.jobs is not None and args.jobs < 1:
        raise UsageError(f"--jobs {args.jobs}: must be >= 1")
    from telehaptic.experiments.executors import check_address

    check_address(args.cluster, args.pair)
    jobs = args.jobs if args.jobs is not None else _cores()
    ran_on = args.cluster or f"this machine, {jobs} jobs"
    exp = load_experiment(experiment_path(args.file), args.profile)
    out = Path(args.out)
    if not args.no_figures:  # before the grid runs, not after: the roles' image has no matplotlib
        try:
            import matplotlib  # noqa: F401
        except ImportError:
            raise UsageError(
                "experiment: matplotlib is not installed (the figures need it): add --no-figures"
            ) from None
    SAY.info(f"experiment {exp.name}: {len(exp.tasks)} runs in {len(exp.sets)} sets, {ran_on} -> {out}")
    _say_how_perception_runs()
    # Ctrl-C keeps the finished runs, also where a shell without job control started this
    # in the background with SIGINT ignored (Python would leave it ignored)
    signal.signal(signal.SIGINT, signal.default_int_handler)
    t0 = time.monotonic()
    try:
        records = run_experiment(exp, out, partial(_runner, args.cluster, args.pair, jobs), args.resume)
    except KeyboardInterrupt:
        SAY.warning(
            f"\ntelehaptic: interrupted; finished runs are kept in {out / 'results.jsonl'}: rerun with --resume"
        )
        return 130
    wall = time.monotonic() - t0
    titles = {s["name"]: s.get("title", "") for s in exp.sets}
    cells = write_report(out, exp.name, exp.description, records, titles, wall)
    write_provenance(out, ran_on, wall)
    if not args.no_figures:
        from telehaptic.experiments.figures import make_figures  # matplotlib: only with figures

        first = exp.sets[0]
        make_figures(out / "figures", cells, tuple(first["set"]), jobs, first["profile"])
    failed = sum("error" in r for r in records)
    print(f"{len(records)} runs ({failed} failed) in {wall:.1f} s: {out / 'tables.md'}")
    return 0
