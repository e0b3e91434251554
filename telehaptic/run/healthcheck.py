"""`python -m telehaptic.run.healthcheck tcp|udp PORT`: exit 0 when a socket of this
container listens on PORT (TCP) or is bound to it (UDP), else 1. The containers'
healthcheck (compose.yaml): it reads /proc/net, so it opens no connection that the
Zenoh listener or the relay would take for a peer."""

from __future__ import annotations

import sys
from pathlib import Path

TCP_LISTEN = "0A"  # the state column of /proc/net/tcp
UDP_UNCONNECTED = "07"


def bound(proto: str, port: int, proc_net: Path = Path("/proc/net")) -> bool:
    want = TCP_LISTEN if proto == "tcp" else UDP_UNCONNECTED
    for table in (proto, proto + "6"):
        try:
            rows = (proc_net / table).read_text().splitlines()[1:]
        except OSError:
            continue
        for row in rows:
            cols = row.split()
            if len(cols) > 3 and int(cols[1].rsplit(":", 1)[1], 16) == port and cols[3] == want:
                return True
    return False


def main(argv: list[str]) -> int:
    if len(argv) != 2 or argv[0] not in ("tcp", "udp") or not argv[1].isdigit():
        print("usage: python -m telehaptic.run.healthcheck tcp|udp PORT", file=sys.stderr)
        return 2
    return 0 if bound(argv[0], int(argv[1])) else 1


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
