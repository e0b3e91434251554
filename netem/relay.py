"""The netem relay: Zenoh's TCP or UDP traffic between the two roles, delayed,
jittered, rate-capped, dropped and cut per direction, with byte and packet
counters, and settings that can change while it runs.

Kernel netem is not available on these machines; this is the project's own.
Directions: "m2s" is what the listening side (the master connects here)
sends towards the forward address (the slave), "s2m" the way back.

When each packet leaves is the link model's decision (netem.model), the
same code a simulated session's delay line runs on virtual time. Over TCP
the byte stream is delayed in order (jitter never reorders a stream; loss
does not apply: TCP would retransmit, so an outage holds the bytes until it
ends). Over UDP datagrams are delayed, reordered when jitter says so (the
relay sets `reorder`), dropped (Bernoulli, Gilbert-Elliott bursts),
duplicated, and discarded during an outage. Each direction has one scheduler thread that
sleeps until the next departure: a departure is late by the thread's wake-up
latency only (`python -m bench.distributed latency` measures it).

The master's leg (master <-> relay) and the slave's (relay <-> slave) are also
counted as a packet capture would count them (netem.legs; `stats()["leg"]`,
`stats()["forward_leg"]`): over TCP the kernel's own segment counters of
each accepted connection (TCP_INFO: data, ACKs, keep-alives, handshakes),
over UDP the datagrams; L2 bytes add each packet's Ethernet, IP and TCP
(with the options in use) or UDP headers to the payload.
"""

from __future__ import annotations

import socket
import threading
import time
import typing
from dataclasses import dataclass, field, replace

import numpy as np

from .legs import ETHERNET_BYTES, UDP_HEADER_BYTES, LegCount, tcp_leg_count
from .model import LinkParams
from .scheduler import Scheduler

DIRECTIONS = ("m2s", "s2m")
UDP_BUFFER_BYTES = 4 << 20
# A UDP client (source address) with no traffic either way for this long is
# forgotten, its upstream socket closed: every Zenoh redial comes from a new
# port, so a relay that lives through many outages would otherwise keep a
# socket and a thread per dial. A live link never idles this long (keep-alives
# every lease/4 = 0.75 s).
UDP_IDLE_S = 60.0
# At most this many UDP clients at once; a new one past it evicts the one quiet the longest
# (a socket and a thread for each of 3 000 source ports in a second would stop the relay
# forwarding). The roles are one client; a redial is a new one.
MAX_UDP_PEERS = 64


@dataclass
class Relay:
    """A TCP or UDP relay from `listen` (host, port) to `forward` (host, port)."""

    transport: str
    listen: tuple[str, int]
    forward: tuple[str, int]
    params: dict[str, LinkParams]
    seed: int = 0
    schedulers: dict[str, Scheduler] = field(default_factory=dict)
    _threads: list = field(default_factory=list)
    _stop: threading.Event = field(default_factory=threading.Event)
    connections: int = 0
    udp_idle_s: float = UDP_IDLE_S
    evicted: int = 0  # UDP clients evicted by MAX_UDP_PEERS
    control_refused: int = 0  # control commands without the secret (serve_control)
    _legs: dict[int, tuple[socket.socket, LegCount]] = field(default_factory=dict)  # TCP: per connection
    _forward_legs: dict[int, tuple[socket.socket, LegCount]] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.transport not in ("tcp", "udp"):
            raise ValueError(f"relay transport must be tcp or udp, not {self.transport!r}")
        seeds = np.random.SeedSequence(self.seed).spawn(2)
        stream = self.transport == "tcp"
        for name, s in zip(DIRECTIONS, seeds, strict=True):
            # datagrams that jitter overtakes arrive out of order, as on a real network
            params = self.params[name] if stream else replace(self.params[name], reorder=True)
            self.schedulers[name] = Scheduler(
                name, params, np.random.default_rng(s), stream, self._send_tcp if stream else self._send_udp
            )
        family = socket.AF_INET6 if ":" in self.listen[0] else socket.AF_INET
        kind = socket.SOCK_STREAM if stream else socket.SOCK_DGRAM
        self.sock = socket.socket(family, kind)
        self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        if not stream:  # a burst must wait in the kernel, not be dropped, while a thread is busy
            self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, UDP_BUFFER_BYTES)
        self.sock.bind(self.listen)
        if stream:
            self.sock.listen(8)
        self.sock.settimeout(0.2)
        self._udp_peers: dict[tuple, socket.socket] = {}
        self._udp_last: dict[tuple, float] = {}  # client -> time of its last packet, either way
        self._udp_count: dict[tuple, int] = {}  # client -> datagrams it sent
        self._udp_lock = threading.Lock()

    # --- TCP ---------------------------------------------------------------------
    @staticmethod
    def _send_tcp(dest: object, data: bytes) -> None:
        typing.cast(socket.socket, dest).sendall(data)

    def _pump(self, src: socket.socket, dst: socket.socket, direction: str) -> None:
        sched = self.schedulers[direction]
        while not self._stop.is_set():
            try:
                data = src.recv(65536)
            except TimeoutError:
                continue
            except OSError:
                break
            if not data:
                break
            sched.offer(dst, data)

        # The peer closed: close the other side once what is queued has left.
        def closer() -> None:  # once this connection's own bytes have left
            while sched.pending_for(dst) and not self._stop.is_set():
                time.sleep(0.01)
            sched.forget(dst)
            self._count_legs()  # the kernel's counters go with the socket
            for s in (src, dst):
                try:
                    s.shutdown(socket.SHUT_RDWR)
                except OSError:
                    pass

        threading.Thread(target=closer, daemon=True).start()

    def _accept_loop(self) -> None:
        while not self._stop.is_set():
            try:
                client, _ = self.sock.accept()
            except TimeoutError:
                continue
            except OSError:
                return
            try:
                upstream = socket.create_connection(self.forward, timeout=2.0)
            except OSError:
                client.close()
                continue
            for s in (client, upstream):
                s.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
                s.settimeout(0.2)
            self.connections += 1
            self._legs[id(client)] = (client, LegCount())
            self._forward_legs[id(upstream)] = (upstream, LegCount())
            for src, dst, direction in ((client, upstream, "m2s"), (upstream, client, "s2m")):
                t = threading.Thread(target=self._pump, args=(src, dst, direction), daemon=True)
                t.start()
                self._threads.append(t)

    # --- UDP ---------------------------------------------------------------------
    def _send_udp(self, dest: object, data: bytes) -> None:
        sock, addr = typing.cast("tuple[socket.socket, tuple | None]", dest)  # as _udp_loop offers it
        if addr is None:
            sock.send(data)
        else:
            sock.sendto(data, addr)

    def _udp_upstream(self, client_addr: tuple) -> socket.socket:
        with self._udp_lock:
            self._udp_last[client_addr] = time.monotonic()
            self._udp_count[client_addr] = self._udp_count.get(client_addr, 0) + 1
            up = self._udp_peers.get(client_addr)
            if up is not None:
                return up
            if len(self._udp_peers) >= MAX_UDP_PEERS:  # a flood of sources: the least used goes
                victim = min(self._udp_peers, key=lambda a: (self._udp_count.get(a, 0), self._udp_last.get(a, 0.0)))
                self._udp_peers.pop(victim).close()  # its thread ends on the closed socket
                self._udp_last.pop(victim, None)
                self._udp_count.pop(victim, None)
                self.evicted += 1
            family = socket.AF_INET6 if ":" in self.forward[0] else socket.AF_INET
            up = socket.socket(family, socket.SOCK_DGRAM)
            up.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, UDP_BUFFER_BYTES)
            up.connect(self.forward)
            up.settimeout(0.2)
            self._udp_peers[client_addr] = up
            self.connections += 1
        t = threading.Thread(target=self._udp_back, args=(up, client_addr), daemon=True)
        t.start()
        self._threads = [x for x in self._threads if x.is_alive()] + [t]
        return up

    def _udp_back(self, up: socket.socket, client_addr: tuple) -> None:
        while not self._stop.is_set():
            try:
                data = up.recv(65536)
            except TimeoutError:
                if self._forget_if_idle(up, client_addr):
                    return
                continue
            except OSError:
                return
            self._udp_last[client_addr] = time.monotonic()
            self.schedulers["s2m"].offer((self.sock, client_addr), data)

    def _forget_if_idle(self, up: socket.socket, client_addr: tuple) -> bool:
        with self._udp_lock:
            if time.monotonic() - self._udp_last.get(client_addr, 0.0) <= self.udp_idle_s:
                return False
            if self._udp_peers.get(client_addr) is up:
                del self._udp_peers[client_addr]
                del self._udp_last[client_addr]
                self._udp_count.pop(client_addr, None)
        up.close()  # a datagram still queued for it is dropped (the scheduler skips OSError)
        return True

    def _udp_loop(self) -> None:
        while not self._stop.is_set():
            try:
                data, addr = self.sock.recvfrom(65536)
            except TimeoutError:
                continue
            except OSError:
                return
            try:
                up = self._udp_upstream(addr)
            except (OSError, RuntimeError):  # out of sockets or threads: drop it, keep serving
                self.schedulers["m2s"].model.counters.dropped += 1
                continue
            self.schedulers["m2s"].offer((up, None), data)

    # --- control -----------------------------------------------------------------
    def start(self) -> Relay:
        target = self._accept_loop if self.transport == "tcp" else self._udp_loop
        t = threading.Thread(target=target, name="relay-listen", daemon=True)
        t.start()
        self._threads.append(t)
        return self

    def update(self, direction: str, **changes) -> None:
        """Change one direction's settings ("both" for the two) while running."""
        for name in DIRECTIONS if direction == "both" else (direction,):
            if name not in self.schedulers:
                raise ValueError(f"direction must be m2s, s2m or both, not {direction!r}")
            sched = self.schedulers[name]
            sched.set_params(replace(sched.params, **changes))

    def _count_legs(self) -> None:
        for legs in (self._legs, self._forward_legs):
            for key, (sock, last) in list(legs.items()):
                now = tcp_leg_count(sock)
                if now is not None and now.segs_in >= last.segs_in:
                    legs[key] = (sock, now)

    def leg(self, forward: bool = False) -> dict:
        """The master's leg (or with `forward` the slave's: relay <-> slave), per direction:
        packets and L2 bytes (module docstring)."""
        if self.transport == "tcp":
            self._count_legs()
            counts = [c for _, c in (self._forward_legs if forward else self._legs).values()]
            # segments the relay's socket received and sent: on the master's leg m2s comes in,
            # on the slave's it goes out
            got = (sum(c.segs_in for c in counts), sum(c.bytes_in for c in counts))
            gave = (sum(c.segs_out for c in counts), sum(c.bytes_out for c in counts))
            head_in = sum(c.segs_in * c.header_bytes for c in counts)
            head_out = sum(c.segs_out * c.header_bytes for c in counts)
            into, out_of = (gave, got) if forward else (got, gave)  # (m2s, s2m)
            pkts = {"m2s": into[0], "s2m": out_of[0]}
            payload = {"m2s": into[1], "s2m": out_of[1]}
            headers = {"m2s": head_out, "s2m": head_in} if forward else {"m2s": head_in, "s2m": head_out}
            counted = "tcp_info segments"
        else:  # the datagrams as they entered (before the link model's loss) or left the relay
            m2s, s2m = self.schedulers["m2s"], self.schedulers["s2m"]
            if forward:
                pkts = {"m2s": m2s.stats.packets_out, "s2m": s2m.model.counters.packets_in}
                payload = {"m2s": m2s.stats.bytes_out, "s2m": s2m.model.counters.bytes_in}
            else:
                pkts = {"m2s": m2s.model.counters.packets_in, "s2m": s2m.stats.packets_out}
                payload = {"m2s": m2s.model.counters.bytes_in, "s2m": s2m.stats.bytes_out}
            family_ip = 40 if ":" in (self.forward if forward else self.listen)[0] else 20
            headers = {d: n * (ETHERNET_BYTES + family_ip + UDP_HEADER_BYTES) for d, n in pkts.items()}
            counted = "udp datagrams"
        out: dict[str, object] = {"counted": counted}
        for d in DIRECTIONS:
            out[f"{d}_packets"] = pkts[d]
            out[f"{d}_l2_bytes"] = payload[d] + headers[d]
        return out

    def stats(self) -> dict:
        out: dict[str, object] = {}
        for name, sched in self.schedulers.items():
            p = sched.params
            settings = {"delay_ms": p.delay_s * 1e3, "jitter_ms": p.jitter_s * 1e3, "outage": p.outage}
            out[name] = sched.stats.as_dict(sched.model.counters) | settings
        out["connections"] = self.connections
        out["leg"] = self.leg()
        out["forward_leg"] = self.leg(forward=True)
        out["control_refused"] = self.control_refused
        if self.transport == "udp":
            out["udp_clients"] = len(self._udp_peers)  # the ones not yet forgotten (UDP_IDLE_S)
            out["udp_evicted"] = self.evicted
        return out

    def close(self) -> None:
        self._stop.set()
        for s in self.schedulers.values():
            s.close()
        with self._udp_lock:
            socks = [self.sock, *self._udp_peers.values()]
        for sock in socks:
            try:
                sock.close()
            except OSError:
                pass
