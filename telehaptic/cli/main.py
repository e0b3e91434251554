"""`telehaptic`: the command line parsed, the command dispatched, and every error a user
can cause said in one line.

Exit status: 0 for a completed session (goal reached or not), 2 for bad usage
or bad config (one line on stderr naming the problem), 1 for an internal failure.
"""

from __future__ import annotations

import os
import sys

from telehaptic.chatter import SAY, setup_cli
from telehaptic.cli.parser import build_parser
from telehaptic.common.errors import ConfigError
from telehaptic.files import UsageError
from telehaptic.lifecycle import die_with_parent_from_env


def main(argv: list[str] | None = None) -> int:

    die_with_parent_from_env()  # a role under `run` ends with it (telehaptic/lifecycle.py)
    setup_cli()
    try:
        args = build_parser().parse_args(argv)
        if args.command in ("config", "view", "certs", "pair"):
            from telehaptic.cli import tools  # the commands that simulate nothing: no numpy, no nodes

            return getattr(tools, f"cmd_{args.command}")(args)
        if args.command in ("sim", "experiment"):
            from telehaptic.cli import commands  # the simulating commands, in this process

            return getattr(commands, f"cmd_{args.command}")(args)
        if args.command == "report":
            from telehaptic.cli.report import cmd_report  # each command loads only its own wing

            return cmd_report(args)
        from telehaptic.cli import options  # the processes' options: each role loads its own wing

        if args.command in ("slave", "master"):
            from telehaptic.drivers.roles import run_role  # the nodes, Zenoh: a role process only

            request, sources = options.session_request(args), options.config_sources(args)
            return run_role(options.role_options(args.command, args), request, sources)
        if args.command == "netem":
            from telehaptic.run.netem_role import run_netem  # the relay process: no nodes, no Zenoh

            return run_netem(options.netem_options(args))
        if args.command == "run":
            from telehaptic.run.supervisor import run_session  # `run`: processes, no nodes of its own

            return run_session(options.run_options(args), options.session_request(args), options.config_sources(args))
        SAY.error(f"telehaptic {args.command}: not yet available")
        return 1
    except UsageError as exc:
        SAY.error(str(exc) if str(exc).startswith("telehaptic") else f"telehaptic: {exc}")
        return 2
    except ConfigError as exc:
        SAY.error(f"telehaptic: {exc}")
        return 2
    except KeyboardInterrupt:
        SAY.warning("telehaptic: interrupted")
        return 130
    except Exception as exc:  # an internal failure: one line, status 1 (the traceback with TELEHAPTIC_DEBUG)
        if os.environ.get("TELEHAPTIC_DEBUG"):
            raise
        SAY.error(f"telehaptic: internal error: {type(exc).__name__}: {exc} (set TELEHAPTIC_DEBUG=1 for the traceback)")
        return 1


if __name__ == "__main__":
    sys.exit(main())
