"""Zenoh-style endpoints on the command line (`tcp/10.0.0.2:7447`) and free local ports."""

from __future__ import annotations

import socket

from telehaptic.common.errors import ConfigError


def parse_endpoint(text: str, protocols: tuple[str, ...] = ("tcp", "udp")) -> tuple[str, str, int]:
    """`tcp/10.0.0.2:7447` or `udp/[::1]:7447` (or `tls/...` for a role) -> (protocol, host, port)."""
    proto, sep, rest = text.partition("/")
    host, colon, port = rest.rpartition(":")
    if not sep or proto not in protocols or not colon or not port.isdigit() or not host:
        raise ConfigError(f"endpoint {text!r}: expected " + " or ".join(f"{p}/HOST:PORT" for p in protocols))
    return proto, host.strip("[]"), int(port)


def free_port(kind: int) -> int:
    with socket.socket(socket.AF_INET, kind) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]
