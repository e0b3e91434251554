"""telehaptic/link/endpoints.py: endpoints on the command line, and the local ports `run` picks."""

import socket

import pytest

from telehaptic.common.errors import ConfigError
from telehaptic.link.endpoints import LOWEST_PORT, _ephemeral_low, free_port, parse_endpoint


def test_an_endpoint_parses_or_says_what_it_expected():
    assert parse_endpoint("tcp/10.0.0.2:7447") == ("tcp", "10.0.0.2", 7447)
    assert parse_endpoint("udp/[::1]:7447") == ("udp", "::1", 7447)
    for bad in ("10.0.0.2:7447", "quic/h:1", "tcp/h:", "tcp/:7447"):
        with pytest.raises(ConfigError, match="expected tcp/HOST:PORT or udp/HOST:PORT"):
            parse_endpoint(bad)


@pytest.mark.parametrize("kind", [socket.SOCK_DGRAM, socket.SOCK_STREAM])
def test_free_ports_lie_below_the_range_the_kernel_hands_out(kind):
    """A port from bind(0) can go to another process's outgoing socket before the role binds
    it (three runs at once: "Address already in use"); below the ephemeral range none can."""
    low = _ephemeral_low()
    ports = {free_port(kind) for _ in range(30)}
    assert all(LOWEST_PORT <= p < low for p in ports) and len(ports) > 20  # random, not the next one
    with socket.socket(socket.AF_INET, kind) as s:
        s.bind(("127.0.0.1", ports.pop()))  # and free
