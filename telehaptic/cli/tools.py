"""The commands that simulate nothing: `config`, `view`, `pair`, `certs`. None of them imports
a node, numpy or the simulator (docs/design.md, "Start-up")."""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
from pathlib import Path

from telehaptic.common.errors import ConfigError
from telehaptic.configfile import config_hash, config_toml, load_config
from telehaptic.files import UsageError
from telehaptic.link.certs import make_certs
from telehaptic.link.pairing import DASK_FILES, make_pairing, read_pairing, write_dask_files


def cmd_view(args: argparse.Namespace) -> int:
    """Open recordings in the native viewer, or serve them to a browser with --web."""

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

    cfg = load_config(args.config, args.set, profile=args.profile)
    sys.stdout.write(f"# profile {args.profile}, config_hash {config_hash(cfg)}\n{config_toml(cfg)}")
    return 0


def cmd_pair(args: argparse.Namespace) -> int:

    path = Path(args.file)
    if args.if_missing and path.exists():
        pairing = read_pairing(path)
        print(f"the pairing {pairing.fingerprint} is in {args.file} already")
    else:
        try:
            pairing = make_pairing(path)
        except OSError as exc:
            raise ConfigError(f"pair {args.file}: cannot write there ({exc.strerror})") from None
        print(
            f"made the pairing {pairing.fingerprint} in {args.file} (mode 0600): copy it to the other host "
            f"(scp -p keeps the mode) and give both roles --pair {args.file}"
        )
    if args.dask:
        try:
            write_dask_files(pairing, Path(args.dask))
        except OSError as exc:
            raise ConfigError(f"pair --dask {args.dask}: cannot write there ({exc.strerror})") from None
        print(
            f"wrote {', '.join(DASK_FILES)} in {args.dask} (mode 0600): the scheduler and workers take "
            "--tls-ca-file ca.pem --tls-cert cluster.pem (docs/sweeps.md)"
        )
    return 0


def cmd_certs(args: argparse.Namespace) -> int:

    try:
        out = make_certs(Path(args.dir), args.host)
    except OSError as exc:
        raise ConfigError(f"certs {args.dir}: cannot write there ({exc.strerror})") from None
    print(f"made the CA, both roles' certificates and passwords in {args.dir}; use --config {out}")
    return 0
