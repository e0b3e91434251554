"""`telehaptic netem`: the relay as a process of its own, with its control port and report."""

from __future__ import annotations

import json
import math
import signal
import sys
import threading
import time
from typing import Any

from telehaptic.common.errors import ConfigError

from .endpoints import parse_endpoint


def run_netem(args: Any) -> int:
    from telehaptic.netem.model import GilbertElliott, LinkParams
    from telehaptic.netem.relay import Relay, serve_control

    if len(args.listen) != 1 or len(args.forward) != 1:
        raise ConfigError("netem needs exactly one --listen EP and one --forward EP")
    proto, lhost, lport = parse_endpoint(args.listen[0])
    fproto, fhost, fport = parse_endpoint(args.forward[0])
    if proto != fproto:
        raise ConfigError(f"--listen is {proto} but --forward is {fproto}")
    control_at = None
    if args.control:
        chost, _, cport = args.control.rpartition(":")
        if not cport.isdigit() or not 1 <= int(cport) <= 65535:
            raise ConfigError(f"--control {args.control}: expected HOST:PORT with a port in 1-65535")
        control_at = (chost or "127.0.0.1", int(cport))
    if not (math.isfinite(args.report_every_s) and args.report_every_s > 0):
        raise ConfigError(f"--report-every-s {args.report_every_s}: must be a number > 0")
    burst = None
    if args.burst:
        try:
            p_gb, p_bg = (float(x) for x in args.burst.split(","))
            burst = GilbertElliott(p_gb, p_bg)
        except ValueError as exc:
            raise ConfigError(f"--burst {args.burst}: expected P_GB,P_BG in [0, 1] ({exc})") from None
    try:
        base = LinkParams(
            delay_s=args.delay_ms / 1000.0,
            jitter_s=args.jitter_ms / 1000.0,
            loss=args.loss,
            burst=burst,
            duplicate=args.duplicate,
            rate_bps=args.rate_bps,
        )
    except ValueError as exc:
        raise ConfigError(str(exc)) from None
    relay = Relay(proto, (lhost, lport), (fhost, fport), {"m2s": base, "s2m": base}, args.seed).start()
    stop = threading.Event()
    for sig in (signal.SIGTERM, signal.SIGINT):
        signal.signal(sig, lambda *_: stop.set())
    ctl = None
    if control_at is not None:
        try:
            ctl = serve_control(relay, *control_at, stop)
        except OSError as exc:
            relay.close()
            raise ConfigError(f"--control {args.control}: cannot listen there ({exc.strerror})") from None
    from telehaptic.files import write_atomically

    def report() -> None:
        if args.report:
            st = relay.stats()
            write_atomically(
                args.report,
                json.dumps(
                    {
                        "role": "netem",
                        "transport": proto,
                        "directions": {d: st[d] for d in ("m2s", "s2m")},
                        "connections": st["connections"],
                        "leg": st["leg"],
                        "forward_leg": st["forward_leg"],
                    }
                )
                + "\n",
            )

    last = time.monotonic()
    while not stop.wait(0.5):
        if time.monotonic() - last >= args.report_every_s:
            last = time.monotonic()
            report()
            st = relay.stats()
            print(
                f"netem: m2s {st['m2s']['bytes_out']} B / {st['m2s']['packets_out']} pkts, "
                f"s2m {st['s2m']['bytes_out']} B / {st['s2m']['packets_out']} pkts",
                file=sys.stderr,
                flush=True,
            )
    time.sleep(max(args.delay_ms / 1000.0, 0.05) + 0.05)  # let what is in flight leave
    report()
    relay.close()
    if ctl is not None:
        ctl.close()
    return 0
