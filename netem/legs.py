"""Each leg counted as a packet capture would count it: over TCP the kernel's own segment
counters of a connection (TCP_INFO: data, ACKs, keep-alives, handshakes), with the header
bytes of the options in use."""

from __future__ import annotations

import socket
import struct
from dataclasses import dataclass

ETHERNET_BYTES, UDP_HEADER_BYTES, TCP_HEADER_BYTES, TCP_TIMESTAMPS_BYTES = 14, 8, 20, 12
_TCP_INFO_BYTES = 208  # up to tcpi_bytes_sent (linux/tcp.h, Linux >= 4.19)
_TCPI_OPT_TIMESTAMPS = 1


@dataclass(frozen=True)
class LegCount:
    """One connection of the master's leg as its relay-side socket saw it: segments and
    payload bytes in (m2s) and out (s2m), and the bytes of one segment's headers."""

    segs_in: int = 0
    segs_out: int = 0
    bytes_in: int = 0
    bytes_out: int = 0
    header_bytes: int = 0


def tcp_leg_count(sock: socket.socket) -> LegCount | None:
    """The kernel's counters of a connected TCP socket (None when it cannot give them)."""
    try:
        raw = sock.getsockopt(socket.IPPROTO_TCP, socket.TCP_INFO, _TCP_INFO_BYTES)
        ipv6 = sock.family == socket.AF_INET6
    except OSError:
        return None
    if len(raw) < _TCP_INFO_BYTES:
        return None
    options = raw[5]
    _, bytes_received = struct.unpack_from("=QQ", raw, 120)  # bytes acked, received
    segs_out, segs_in = struct.unpack_from("=II", raw, 136)
    (bytes_sent,) = struct.unpack_from("=Q", raw, 200)  # retransmissions included: they are on the wire
    tcp = TCP_HEADER_BYTES + (TCP_TIMESTAMPS_BYTES if options & _TCPI_OPT_TIMESTAMPS else 0)
    header = ETHERNET_BYTES + (40 if ipv6 else 20) + tcp
    return LegCount(segs_in, segs_out, bytes_received, bytes_sent, header)
