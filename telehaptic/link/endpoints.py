"""Zenoh-style endpoints on the command line (`tcp/10.0.0.2:7447`) and free local ports."""

from __future__ import annotations

import ipaddress
import random
import socket
from pathlib import Path

from telehaptic.common.errors import ConfigError


def parse_endpoint(text: str, protocols: tuple[str, ...] = ("tcp", "udp")) -> tuple[str, str, int]:
    """`tcp/10.0.0.2:7447` or `udp/[::1]:7447` (or `tls/...` for a role) -> (protocol, host, port)."""
    proto, sep, rest = text.partition("/")
    host, colon, port = rest.rpartition(":")
    if not sep or proto not in protocols or not colon or not port.isdigit() or not host:
        raise ConfigError(f"endpoint {text!r}: expected " + " or ".join(f"{p}/HOST:PORT" for p in protocols))
    return proto, host.strip("[]"), int(port)


LOWEST_PORT = 20000  # free ports are picked from here up to the kernel's ephemeral range


def bare_endpoint(endpoint: str) -> str:
    """An endpoint without Zenoh's options (`quic/HOST:PORT?mixed_rel=1` -> `quic/HOST:PORT`)."""
    return endpoint.split("?", 1)[0]


def spoken_protocol(endpoints: list[str]) -> str:
    """The protocol a role's Zenoh session speaks (tls, quic, tcp, udp): its first endpoint's."""
    return endpoints[0].split("/", 1)[0]


def _ephemeral_low() -> int:
    """The first port the kernel hands out for bind(0) and outgoing sockets (Linux: 32768)."""
    try:
        return int(Path("/proc/sys/net/ipv4/ip_local_port_range").read_text().split()[0])
    except (OSError, ValueError, IndexError):
        return 32768


def free_port(kind: int) -> int:
    """A local port free now, below the ephemeral range: one that bind(0) gave was handed to
    another process's socket (a Zenoh session dialling, the relay's) between our close and the
    role's bind, under load ("Address already in use": 1 of 12 runs three at a time);
    below that range only a process that binds a chosen port can take it."""
    low = _ephemeral_low()
    picker = random.SystemRandom()
    for _ in range(200):
        port = picker.randrange(LOWEST_PORT, low) if low > LOWEST_PORT + 100 else 0
        with socket.socket(socket.AF_INET, kind) as s:
            try:
                s.bind(("127.0.0.1", port))
            except OSError:
                continue
            return s.getsockname()[1]
    with socket.socket(socket.AF_INET, kind) as s:  # a crowded range: the kernel's choice
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def host_is_loopback(host: str) -> bool:
    """Whether a host name or address is this machine only (127.0.0.0/8, ::1, localhost)."""
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False
