"""The `telehaptic` command line's parser: every command's options, their help and the
examples each command's help ends with (docs/contract.md "CLI")."""

from __future__ import annotations

import argparse

from telehaptic.cli.examples import EXAMPLES
from telehaptic.cli.parsing import Parser, VersionAction, float_arg, int_arg


# what `telehaptic COMMAND --help` ends with: the commands a user types first
def add_config_options(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--profile",
        default="default",
        metavar="NAME",
        help="a named profile under the config: thesis (the thesis's protocol as written), dense (every stream "
        "every tick), ... (config/profiles/; docs/configuration.md)",
    )
    p.add_argument(
        "--config",
        action="append",
        default=[],
        metavar="FILE",
        help="a TOML file layered over config/defaults.toml (repeatable)",
    )
    p.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override one config key, e.g. --set prf.a_max=2.0 (repeatable)",
    )


def add_session_options(p: argparse.ArgumentParser, default_delay_ms: float, spawns_viewer: bool = True) -> None:
    """The options of docs/contract.md. Those that set a config key (delay, jitter, loss,
    deadband, noise, rate, time limit) default to the config's value: they are
    applied after --config and --set, and one that is not given changes nothing."""
    add_config_options(p)
    p.add_argument("--map", default="map1", metavar="NAME_OR_FILE", help="map1, map2, map3 or a map TOML")
    p.add_argument("--algorithm", default="prf", choices=("prf", "vfh"), help="force generator")
    p.add_argument(
        "--delay-ms",
        type=float_arg,
        metavar="MS",
        help=f"one-way delay (link.delay_ms; {default_delay_ms:g} unless configured)",
    )
    p.add_argument("--jitter-ms", type=float_arg, metavar="MS", help="delay jitter, std. dev. (link.jitter_ms)")
    p.add_argument("--loss", type=float_arg, metavar="P", help="packet loss probability (link.loss)")
    p.add_argument("--deadband", metavar="none|constant:D|relative:E", help="wave coder (deadband.*)")
    p.add_argument("--noise", type=float_arg, metavar="SIGMA_M", help="sonar range noise in m (sonar.noise_std_m)")
    p.add_argument("--rate-hz", type=float_arg, metavar="HZ", help="wave/haptic loop rate (session.rate_hz)")
    p.add_argument("--seed", type=int_arg, default=0, metavar="N", help="seed of everything random")
    p.add_argument("--time-limit", type=float_arg, metavar="S", help="seconds before giving up (session.time_limit_s)")
    p.add_argument(
        "--operator",
        choices=("autopilot", "keyboard", "gamepad", "replay"),
        help="who drives: the PD autopilot (operator.kind; autopilot unless configured), a person, or a recorded one",
    )
    p.add_argument("--json", metavar="FILE", help="write the run summary ('-' for stdout)")
    p.add_argument("--rrd", metavar="FILE", help="write the Rerun recording")
    p.add_argument(
        "--viewer",
        nargs="?",
        const="spawn",
        metavar="ADDR",
        help=(
            "stream live to a Rerun viewer: spawn one, or send to HOST:PORT / rerun+http://HOST:PORT/proxy"
            if spawns_viewer
            else "stream live to the Rerun viewer at HOST:PORT or rerun+http://HOST:PORT/proxy "
            "(a role spawns none: start `rerun` yourself)"
        ),
    )


def add_web_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--web", action="store_true", help="serve the Rerun web viewer and stream the session to it")
    p.add_argument("--web-port", type=int_arg, default=9090, metavar="PORT", help="the web viewer's HTTP port")
    p.add_argument(
        "--web-bind",
        default="127.0.0.1",
        metavar="HOST",
        help="where the web viewer listens (0.0.0.0: for browsers elsewhere; docs/viewer.md)",
    )
    p.add_argument(
        "--web-grpc-port",
        type=int_arg,
        default=0,
        metavar="PORT",
        help="the port the browser fetches the data from (default: a free one; fix it for an SSH forward)",
    )


def add_input_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--record-input", metavar="FILE", help="write a person's input, tick by tick (JSON lines)")
    p.add_argument(
        "--replay-input", metavar="FILE", help="drive with a recorded person's input (--operator replay implied)"
    )


def _add_sim(sub: argparse._SubParsersAction) -> None:
    """`telehaptic sim`: a simulated session."""
    sim = sub.add_parser("sim", help="a simulated session (one process, virtual time)", epilog=EXAMPLES["sim"])
    add_session_options(sim, 0.0)
    sim.add_argument(
        "--realtime", action="store_true", help="on the wall clock, not virtual time (a person driving needs it)"
    )
    add_input_options(sim)
    add_web_options(sim)


def add_pairing_options(p: argparse.ArgumentParser) -> None:
    """The session's credentials (docs/security.md): a pairing file, or none at all."""
    how = p.add_mutually_exclusive_group()
    how.add_argument(
        "--pair",
        metavar="FILE",
        help="the session's credentials (`telehaptic pair FILE`; the same file on both hosts). "
        "On loopback without it the roles share this user's own",
    )
    how.add_argument(
        "--insecure",
        action="store_true",
        help="no encryption and no authentication: anyone who reaches a port can drive the robot",
    )


def _add_run(sub: argparse._SubParsersAction) -> None:
    """`telehaptic run`: slave, relay and master on loopback."""
    run = sub.add_parser(
        "run", help="a distributed session on loopback (slave, netem relay, master)", epilog=EXAMPLES["run"]
    )
    add_session_options(run, 200.0)
    add_web_options(run)
    add_input_options(run)
    run.add_argument("--transport", choices=("tcp", "udp"), default="tcp")
    run.add_argument(
        "--insecure",
        action="store_true",
        help="no credentials for the run (each run otherwise makes its own): anyone on this machine can drive",
    )
    run.add_argument("--runs-dir", default="runs", metavar="DIR", help="where runs/<timestamp>/ go")
    run.add_argument(
        "--no-recording",
        action="store_true",
        help="no telemetry at all (no session.rrd; for measuring what telemetry costs)",
    )


def _add_roles(sub: argparse._SubParsersAction) -> None:
    """`telehaptic slave` and `telehaptic master`: one role each."""
    for name, text in (("slave", "the robot-side role alone"), ("master", "the operator-side role alone")):
        role = sub.add_parser(name, help=text, epilog=EXAMPLES[name])
        add_session_options(role, 200.0, spawns_viewer=False)
        role.add_argument("--listen", action="append", default=[], metavar="EP", help="e.g. tcp/0.0.0.0:7447")
        role.add_argument("--connect", action="append", default=[], metavar="EP", help="e.g. tcp/10.0.0.2:7447")
        role.add_argument("--session", default=None, help="session id in the key expressions (transport.session)")
        role.add_argument("--report", metavar="FILE", help="write this role's report (JSON) at the end")
        add_pairing_options(role)
        talk = role.add_mutually_exclusive_group()
        talk.add_argument("-v", "--verbose", action="count", default=0, help="and a line a second of its state")
        talk.add_argument("-q", "--quiet", action="count", default=0, help="warnings and errors only")
        if name == "master":
            add_input_options(role)
        if name == "slave":
            role.add_argument(
                "--progress-file",
                metavar="FILE",
                help="rewrite FILE once a second with the robot's state, one JSON line (what `run` shows)",
            )
        role.add_argument(
            "--recording-id",
            metavar="ID",
            help="Rerun recording id, the same for both roles (default: from the session id)",
        )


def _add_netem(sub: argparse._SubParsersAction) -> None:
    """`telehaptic netem`: the relay alone."""
    net = sub.add_parser("netem", help="the delay/jitter/loss relay alone", epilog=EXAMPLES["netem"])
    net.add_argument("--listen", action="append", default=[], metavar="EP", help="where the master connects")
    net.add_argument("--forward", action="append", default=[], metavar="EP", help="the slave's endpoint")
    net.add_argument("--delay-ms", type=float_arg, default=0.0, metavar="MS", help="one-way delay, each direction")
    net.add_argument(
        "--jitter-ms", type=float_arg, default=0.0, metavar="MS", help="delay jitter, std. dev., each direction"
    )
    net.add_argument("--loss", type=float_arg, default=0.0, metavar="P", help="packet loss probability (UDP only)")
    net.add_argument("--burst", metavar="P_GB,P_BG", help="Gilbert-Elliott burst loss (UDP only)")
    net.add_argument("--duplicate", type=float_arg, default=0.0, metavar="P", help="duplication probability (UDP only)")
    net.add_argument("--rate-bps", type=float_arg, default=0.0, metavar="BPS", help="rate cap, 0 for none")
    net.add_argument("--seed", type=int_arg, default=0, metavar="N", help="seed of the loss and jitter draws")
    net.add_argument(
        "--control", metavar="unix:PATH|HOST:PORT", help="JSON control port for run-time changes (TCP needs a secret)"
    )
    net.add_argument(
        "--control-secret-file", metavar="FILE", help="the TCP control port's shared secret (made if missing)"
    )
    net.add_argument("--report", metavar="FILE", help="write the counters (JSON), periodically and at the end")
    net.add_argument(
        "--end-when-idle",
        dest="end_when_idle_s",
        type=float_arg,
        metavar="S",
        help="end by itself S seconds after the session's traffic stops (compose; default: run until stopped)",
    )
    net.add_argument(
        "--report-every-s", type=float_arg, default=5.0, metavar="S", help="how often --report is rewritten"
    )


def _add_report(sub: argparse._SubParsersAction) -> None:
    """`telehaptic report`: the summary of roles started by hand."""
    rep = sub.add_parser(
        "report", help="the summary of roles started by hand, from their --report files", epilog=EXAMPLES["report"]
    )
    rep.add_argument("reports", nargs="+", metavar="FILE", help="SLAVE.json [MASTER.json [NETEM.json]]")
    add_session_options(rep, 200.0)
    # an option not given names nothing: the reports name their session (report_cmd.py)
    rep.set_defaults(map=None, algorithm=None, seed=None, profile=None)


def _add_experiment(sub: argparse._SubParsersAction) -> None:
    """`telehaptic experiment`: a grid of simulated sessions."""
    exp = sub.add_parser("experiment", help="a grid of simulated sessions", epilog=EXAMPLES["experiment"])
    exp.add_argument("file", metavar="FILE.toml", help="an experiment file, or a shipped one's name (smoke, ...)")
    exp.add_argument("--profile", metavar="NAME", help="run every set on this profile instead of the file's")
    where = exp.add_mutually_exclusive_group()
    where.add_argument(
        "--jobs", type=int_arg, metavar="N", help="worker processes on this machine (default: its cores)"
    )
    where.add_argument(
        "--cluster",
        metavar="ADDRESS",
        help="run on the workers of this Dask scheduler: tls://HOST:PORT (with --pair), or tcp://127.0.0.1:PORT",
    )
    exp.add_argument(
        "--pair",
        metavar="FILE",
        help="with --cluster tls://: the cluster's own pairing (`telehaptic pair FILE --dask DIR`)",
    )
    exp.add_argument("--out", default="experiment-out", metavar="DIR", help="where results go")
    exp.add_argument("--resume", action="store_true", help="skip the runs DIR/results.jsonl already holds")
    exp.add_argument("--no-figures", action="store_true", help="skip figures/ (the slowest part of the report)")


def _add_view(sub: argparse._SubParsersAction) -> None:
    """`telehaptic view`: recordings in the Rerun viewer."""
    view = sub.add_parser("view", help="open Rerun recordings (.rrd) in the Rerun viewer", epilog=EXAMPLES["view"])
    view.add_argument("paths", nargs="+", metavar="PATH", help="recordings, or run folders holding session.rrd")
    add_web_options(view)


def _add_pair(sub: argparse._SubParsersAction) -> None:
    """`telehaptic pair`: one file of credentials for both roles."""
    pair = sub.add_parser(
        "pair", help="make the credentials of a slave and a master, in one file for both hosts", epilog=EXAMPLES["pair"]
    )
    pair.add_argument("file", metavar="FILE", help="a new file (mode 0600); never overwritten")
    pair.add_argument(
        "--if-missing", action="store_true", help="keep FILE when it is there already (a pairing step run again)"
    )
    pair.add_argument(
        "--dask",
        metavar="DIR",
        help="also write the pairing's TLS files for a Dask cluster's scheduler and workers (docs/sweeps.md)",
    )


def _add_certs(sub: argparse._SubParsersAction) -> None:
    """`telehaptic certs`: the files of a secured session."""
    certs = sub.add_parser(
        "certs", help="make a CA, the roles' certificates and passwords for a secured session", epilog=EXAMPLES["certs"]
    )
    certs.add_argument("dir", metavar="DIR", help="an empty (or new) folder")
    certs.add_argument(
        "--host",
        action="append",
        default=[],
        metavar="NAME_OR_IP",
        help="the slave's address as the master dials it (repeatable; localhost is always in)",
    )


def _add_config(sub: argparse._SubParsersAction) -> None:
    """`telehaptic config`: the merged configuration."""
    cfg = sub.add_parser("config", help="print the merged configuration as TOML", epilog=EXAMPLES["config"])
    add_config_options(cfg)


def build_parser() -> argparse.ArgumentParser:
    parser = Parser(prog="telehaptic", description="Shared-control haptic teleoperation over a delayed network.")
    parser.add_argument("--version", action=VersionAction, nargs=0, default=argparse.SUPPRESS, help="show it and exit")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=Parser)
    sub.required = True
    for add in (
        _add_sim,
        _add_run,
        _add_roles,
        _add_netem,
        _add_report,
        _add_experiment,
        _add_view,
        _add_pair,
        _add_certs,
        _add_config,
    ):
        add(sub)
    return parser
