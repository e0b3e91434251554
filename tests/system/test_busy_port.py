"""A port another process holds is the user's to change: `netem`, `slave` and `master` say so in
one short line and exit 2 (docs/contract.md), without Zenoh's nested errors and the Rust
source paths in them."""

import socket
import subprocess
import sys

import pytest

pytestmark = pytest.mark.system


@pytest.mark.parametrize("proto", ["tcp", "udp"])
def test_a_busy_port_is_one_short_line_and_exit_2(proto):
    kind = socket.SOCK_STREAM if proto == "tcp" else socket.SOCK_DGRAM
    with socket.socket(socket.AF_INET, kind) as held:
        held.bind(("127.0.0.1", 0))
        if proto == "tcp":
            held.listen()
        port = held.getsockname()[1]
        ep = f"{proto}/127.0.0.1:{port}"
        cases = {
            "netem": ["netem", "--listen", ep, "--forward", f"{proto}/127.0.0.1:9"],
            "slave": ["slave", "--listen", ep, "--time-limit", "2"],
            "master": ["master", "--listen", ep, "--time-limit", "2"],
        }
        for role, argv in cases.items():
            r = subprocess.run([sys.executable, "-m", "telehaptic", *argv], capture_output=True, text=True, timeout=60)
            line = r.stderr.strip()
            assert r.returncode == 2 and r.stderr.count("\n") == 1, (role, r.stderr)
            # the roles name it as they speak it, paired: tls/ for tcp/, quic/ for udp/
            spoken = ep if role == "netem" else ep.replace("tcp/", "tls/").replace("udp/", "quic/")
            assert "Address already in use" in line and spoken in line, (role, line)
            assert ".rs" not in line and "internal error" not in line and len(line) < 200, (role, line)
