"""The commands that run in this process and hand their options to a wing: `sim`,
`experiment`, `view`, `config`, `certs`."""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import signal
import sys
import time
from pathlib import Path

from telehaptic.chatter import SAY
from telehaptic.common.errors import ConfigError
from telehaptic.files import UsageError, write_atomically


def cmd_sim(args: argparse.Namespace) -> int:
    import secrets

    from telehaptic.drivers.sim import run_sim
    from telehaptic.person.inputs import PEOPLE, check_terminal, input_options, replay_of
    from telehaptic.results.summary import summary_table
    from telehaptic.session import session_from_args
    from telehaptic.telemetry.viewer import open_viewer, serve_until_interrupted

    input_options(args)
    cfg, opts, spec = session_from_args(args, distributed=False)
    person = cfg.operator.kind in PEOPLE
    if person and not args.realtime:
        raise UsageError(f"--operator {cfg.operator.kind}: a person drives on the wall clock: add --realtime")
    check_terminal(cfg.operator.kind)
    replay = replay_of(cfg.operator.kind, args)
    viewer = open_viewer(args.viewer, args.web, args.web_port, args.web_bind, args.web_grpc_port)
    tel = None
    if args.rrd or viewer is not None:  # only then is Rerun loaded at all
        from telehaptic.telemetry.recorder import SIM_TIME, Sinks, Telemetry

        sinks = Sinks(Path(args.rrd) if args.rrd else None, viewer.grpc_url if viewer else None)
        rid = f"sim-{spec.name}-{opts.algorithm}-seed{opts.seed}-{secrets.token_hex(3)}"
        tel = Telemetry(sinks, rid, "sim", cfg, spec, SIM_TIME, opts.algorithm)
    tracks: list = []
    if not person:  # Ctrl-C ends the session with its summary, also when SIGINT came ignored
        signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        if args.realtime:
            from telehaptic.person.inputs import console_for

            console = console_for(cfg.operator.kind, cfg.operator.deadman_s) if person else None
            with console if console is not None else contextlib.nullcontext():
                summary = run_sim(
                    opts,
                    cfg,
                    spec,
                    telemetry=tel,
                    realtime=True,
                    console=console,
                    replay=replay,
                    recorded=tracks,
                    interruptible=not person,
                )
        else:
            summary = run_sim(opts, cfg, spec, telemetry=tel, replay=replay, recorded=tracks, interruptible=True)
    finally:
        if tel is not None:
            tel.close()
    if args.record_input and tracks:
        from telehaptic.person.keyboard import write_track

        write_track(args.record_input, tracks[0])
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


def cmd_experiment(args: argparse.Namespace) -> int:
    from telehaptic.experiments.grid import load_experiment, run_experiment
    from telehaptic.results.report import write_report

    if args.jobs < 1:
        raise UsageError(f"--jobs {args.jobs}: must be >= 1")
    exp = load_experiment(Path(args.file), args.profile)
    out = Path(args.out)
    if not args.no_figures:  # before the grid runs, not after: the roles' image has no matplotlib
        try:
            import matplotlib  # noqa: F401
        except ImportError:
            raise UsageError(
                "experiment: matplotlib is not installed (the figures need it): add --no-figures"
            ) from None
    SAY.info(f"experiment {exp.name}: {len(exp.tasks)} runs in {len(exp.sets)} sets, {args.jobs} jobs -> {out}")
    # Ctrl-C keeps the finished runs, also where a shell without job control started this
    # in the background with SIGINT ignored (Python would leave it ignored)
    signal.signal(signal.SIGINT, signal.default_int_handler)
    t0 = time.monotonic()
    try:
        records = run_experiment(exp, out, args.jobs, args.resume)
    except KeyboardInterrupt:
        SAY.warning(
            f"\ntelehaptic: interrupted; finished runs are kept in {out / 'results.jsonl'}: rerun with --resume"
        )
        return 130
    wall = time.monotonic() - t0
    titles = {s["name"]: s.get("title", "") for s in exp.sets}
    cells = write_report(out, exp.name, exp.description, records, titles, wall)
    if not args.no_figures:
        from telehaptic.experiments.figures import make_figures

        first = exp.sets[0]
        make_figures(out / "figures", cells, tuple(first["set"]), args.jobs, first["profile"])
    failed = sum("error" in r for r in records)
    print(f"{len(records)} runs ({failed} failed) in {wall:.1f} s: {out / 'tables.md'}")
    return 0


def cmd_view(args: argparse.Namespace) -> int:
    """Open recordings in the native viewer, or serve them to a browser with --web."""
    import subprocess

    from telehaptic.telemetry.viewer import rerun_executable, serve_until_interrupted, serve_web, viewer_env

    files = []
    for p in map(Path, args.paths):
        f = p / "session.rrd" if p.is_dir() else p
        if not f.is_file():
            raise UsageError(f"view: {p}: no such recording")
        files.append(str(f))
    if args.web:
        serve_until_interrupted(serve_web(args.web_port, args.web_grpc_port, args.web_bind, recordings=files))
        return 0
    viewer = rerun_executable()
    if not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
        raise UsageError(
            "view: no display (DISPLAY/WAYLAND_DISPLAY unset); use --web, or copy the recording "
            f"to a machine with one and run: rerun {' '.join(files)}"
        )
    return subprocess.call([viewer, *files], env=viewer_env())


def cmd_config(args: argparse.Namespace) -> int:
    from telehaptic.configfile import config_hash, config_toml, load_config

    cfg = load_config(args.config, args.set, profile=args.profile)
    sys.stdout.write(f"# profile {args.profile}, config_hash {config_hash(cfg)}\n{config_toml(cfg)}")
    return 0


def cmd_certs(args: argparse.Namespace) -> int:
    from telehaptic.link.certs import make_certs

    try:
        out = make_certs(Path(args.dir), args.host)
    except OSError as exc:
        raise ConfigError(f"certs {args.dir}: cannot write there ({exc.strerror})") from None
    print(f"made the CA, both roles' certificates and passwords in {args.dir}; use --config {out}")
    return 0
