"""A stranger's flood of garbage on a session's key, for the system
test and by hand: connects its own Zenoh session to an endpoint and puts random bytes on
a key as fast as it can, until killed or --seconds.

  python bench/flood.py --connect tcp/127.0.0.1:7447 --key telehaptic/default/m2s/frame

Prints how many it put and the rate, as JSON, at the end.
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import sys
import time

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--connect", required=True, help="a Zenoh endpoint, e.g. tcp/127.0.0.1:7447")
    ap.add_argument("--key", required=True, help="the key to flood, e.g. telehaptic/<session>/m2s/frame")
    ap.add_argument("--seconds", type=float, default=3600.0)
    args = ap.parse_args()
    import zenoh

    from telehaptic.link.zenoh_config import zenoh_config

    stop = False

    def on_term(*_: object) -> None:
        nonlocal stop
        stop = True

    signal.signal(signal.SIGTERM, on_term)
    z = zenoh.open(zenoh_config([], [args.connect]))
    pub = z.declare_publisher(args.key, congestion_control=zenoh.CongestionControl.DROP)
    garbage = [os.urandom(n) for n in (1, 7, 31, 64, 120, 200)]
    n, start = 0, time.monotonic()
    end = start + args.seconds
    while not stop:
        for g in garbage:
            pub.put(g)
        n += len(garbage)
        if n % 6000 == 0 and time.monotonic() > end:
            break
    elapsed = time.monotonic() - start
    print(json.dumps({"put": n, "seconds": round(elapsed, 3), "per_s": round(n / elapsed)}), flush=True)
    z.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
