"""The netem relay on loopback: delay accuracy, order, loss, duplication, outages, runtime control."""

import json
import socket
import struct
import threading
import time

import numpy as np
import pytest

from telehaptic.netem.control import control, serve_control
from telehaptic.netem.model import LinkParams
from telehaptic.netem.relay import Relay
from tests.waiting import wait_until


def _free_port(kind=socket.SOCK_STREAM):
    s = socket.socket(socket.AF_INET, kind)
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    return port


def _tcp_echo():
    srv = socket.socket()
    srv.bind(("127.0.0.1", 0))
    srv.listen(1)

    def run():
        conn, _ = srv.accept()
        with conn:
            while data := conn.recv(65536):
                conn.sendall(data)

    threading.Thread(target=run, daemon=True).start()
    return srv.getsockname()[1]


NONE = LinkParams()  # no impairment


def _relay(transport, forward_port, m2s=NONE, s2m=NONE, seed=0):
    port = _free_port(socket.SOCK_STREAM if transport == "tcp" else socket.SOCK_DGRAM)
    relay = Relay(transport, ("127.0.0.1", port), ("127.0.0.1", forward_port), {"m2s": m2s, "s2m": s2m}, seed).start()
    return relay, port


def test_tcp_delays_the_stream_in_order_and_counts_bytes():
    relay, port = _relay("tcp", _tcp_echo(), LinkParams(delay_s=0.2), LinkParams(delay_s=0.1))
    try:
        c = socket.create_connection(("127.0.0.1", port))
        c.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        n, rtts, got = 40, [], b""
        sent_at = {}
        reader_done = threading.Event()

        def reader():
            nonlocal got
            while len(got) < n * 12:
                got += c.recv(65536)
                while len(got) >= 12 * (len(rtts) + 1):
                    (seq,) = struct.unpack_from("!I", got, 12 * len(rtts))
                    rtts.append(time.monotonic() - sent_at[seq])
            reader_done.set()

        threading.Thread(target=reader, daemon=True).start()
        for i in range(n):
            sent_at[i] = time.monotonic()
            c.sendall(struct.pack("!Id", i, 0.0))
            time.sleep(0.01)
        assert reader_done.wait(5)
        seqs = [struct.unpack_from("!I", got, 12 * i)[0] for i in range(n)]
        assert seqs == list(range(n))  # in order
        rtts = np.array(rtts)
        assert np.all(rtts >= 0.3) and np.median(rtts) - 0.3 < 0.02  # 200 + 100 ms (accuracy: BENCHMARKS.md)
        # a departure is counted just after it is sent: the reader may see the last bytes first
        deadline = time.monotonic() + 1.0
        while relay.stats()["s2m"]["bytes_out"] < n * 12 and time.monotonic() < deadline:
            time.sleep(0.01)
        st = relay.stats()
        assert st["m2s"]["bytes_in"] == st["m2s"]["bytes_out"] == n * 12
        assert st["s2m"]["bytes_out"] == n * 12 and st["m2s"]["late_max_s"] < 0.1
        c.close()
    finally:
        relay.close()


def _udp_sink():
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 8 << 20)  # a slow reader must not lose datagrams
    s.bind(("127.0.0.1", 0))
    s.settimeout(0.5)
    return s


def test_udp_loss_duplicates_and_reordering():
    sink = _udp_sink()
    relay, port = _relay(
        "udp", sink.getsockname()[1], LinkParams(delay_s=0.02, jitter_s=0.005, loss=0.2, duplicate=0.1), seed=3
    )
    try:
        c = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        n = 2000
        got = []

        def read():
            try:
                while True:
                    got.append(struct.unpack("!I", sink.recv(64))[0])
            except TimeoutError:
                pass

        reader = threading.Thread(target=read)
        reader.start()
        for i in range(n):
            c.sendto(struct.pack("!I", i), ("127.0.0.1", port))
            if i % 10 == 0:
                time.sleep(0.001)
        reader.join()
        st = relay.stats()["m2s"]
        assert st["packets_in"] == n
        assert st["dropped"] / n == pytest.approx(0.2, abs=0.03)
        assert st["duplicated"] / (n - st["dropped"]) == pytest.approx(0.1, abs=0.03)
        assert len(got) == st["packets_out"] == n - st["dropped"] + st["duplicated"]
        assert got != sorted(got)  # jitter reorders datagrams
    finally:
        relay.close()


def test_outage_and_delay_change_at_run_time():
    sink = _udp_sink()
    relay, port = _relay("udp", sink.getsockname()[1], LinkParams(delay_s=0.01))
    stop = threading.Event()
    ctl = serve_control(relay, "127.0.0.1", 0, stop)
    cport = ctl.getsockname()[1]
    try:
        c = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)

        def one(tag):
            t = time.monotonic()
            c.sendto(tag, ("127.0.0.1", port))
            try:
                sink.recv(64)
                return time.monotonic() - t
            except TimeoutError:
                return None

        assert one(b"a") == pytest.approx(0.01, abs=0.02)
        assert control(cport, {"set": "m2s", "outage": True}) == {"ok": True}
        assert one(b"b") is None  # nothing passes
        assert control(cport, {"set": "m2s", "outage": False, "delay_ms": 100}) == {"ok": True}
        assert 0.1 <= one(b"c") < 0.15  # the new delay applies
        assert control(cport, {"set": "sideways"})["ok"] is False
        assert control(cport, {"stats": True})["m2s"]["held_in_outage"] == 1
    finally:
        stop.set()
        ctl.close()
        relay.close()


def test_udp_clients_that_went_quiet_are_forgotten_and_a_live_one_is_kept():
    """Every Zenoh redial comes from a new port: the relay drops a client's upstream
    socket once it has been idle for udp_idle_s, and keeps one that is still talking."""
    sink = _udp_sink()
    relay, port = _relay("udp", sink.getsockname()[1])
    relay.udp_idle_s = 0.5
    try:
        quiet, live = (socket.socket(socket.AF_INET, socket.SOCK_DGRAM) for _ in range(2))
        for c in (quiet, live):
            c.settimeout(2.0)
            c.sendto(b"hello", ("127.0.0.1", port))
            _, up = sink.recvfrom(64)
            sink.sendto(b"back", up)  # the way back reaches the client
            assert c.recv(64) == b"back"
        assert relay.stats()["udp_clients"] == 2
        deadline = time.monotonic() + 1.5
        while time.monotonic() < deadline:  # one keeps talking, the other is silent
            live.sendto(b"tick", ("127.0.0.1", port))
            sink.recvfrom(64)
            time.sleep(0.1)
        assert relay.stats()["udp_clients"] == 1
        live.sendto(b"still here", ("127.0.0.1", port))
        assert sink.recvfrom(64)[1] == up  # the live client kept its upstream socket
        quiet.sendto(b"back again", ("127.0.0.1", port))
        data, new_up = sink.recvfrom(64)
        assert data == b"back again" and relay.stats()["connections"] == 3  # a new mapping
        sink.sendto(b"reply", new_up)
        assert quiet.recv(64) == b"reply"
    finally:
        relay.close()


def test_the_master_leg_counts_packets_and_l2_bytes_as_a_capture_would():
    """stats()["leg"] (the summary's wire.*_leg_*): over TCP the kernel's segments of the
    accepted connection, data and ACKs alike; over UDP the datagrams, each with its
    Ethernet, IPv4 and UDP headers (42 bytes)."""
    relay, port = _relay("tcp", _tcp_echo())
    try:
        c = socket.create_connection(("127.0.0.1", port))
        c.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        n = 30
        for i in range(n):  # one segment each (no delay, 20 ms apart), and its echo back
            c.sendall(struct.pack("!Id", i, 0.0))
            time.sleep(0.02)
        deadline = time.monotonic() + 2.0
        while relay.stats()["s2m"]["bytes_out"] < n * 12 and time.monotonic() < deadline:
            time.sleep(0.01)
        leg = relay.stats()["leg"]
        assert leg["counted"] == "tcp_info segments"
        # the handshake's SYN and ACK, n data segments; echoes are ACKed by the client, alone
        # or with its next data segment
        assert n + 2 <= leg["m2s_packets"] <= 2 * n + 2
        assert n + 1 <= leg["s2m_packets"] <= 2 * n + 2  # SYN-ACK, n echoes (and the ACKs of ours)
        header = leg["m2s_l2_bytes"] - n * 12  # the payload is n * 12 bytes each way
        assert header in (leg["m2s_packets"] * 66, leg["m2s_packets"] * 54)  # with or without timestamps
        assert leg["s2m_l2_bytes"] - n * 12 == leg["s2m_packets"] * (header // leg["m2s_packets"])
        c.close()
    finally:
        relay.close()
    sink = _udp_sink()
    relay, port = _relay("udp", sink.getsockname()[1], LinkParams(loss=0.5), seed=1)
    try:
        c = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        for i in range(100):
            c.sendto(struct.pack("!I", i), ("127.0.0.1", port))
        wait_until(lambda: relay.stats()["leg"]["m2s_packets"] >= 100, 5.0, "the relay counted the datagrams")
        leg = relay.stats()["leg"]
        # what the master sent counts on its leg, lost on the link model or not
        assert leg["m2s_packets"] == 100 and leg["m2s_l2_bytes"] == 100 * (4 + 42)
        assert leg["s2m_packets"] == 0 and leg["s2m_l2_bytes"] == 0
    finally:
        relay.close()


@pytest.fixture
def control_port():
    """A TCP relay with its control port: (relay, port)."""
    relay, _ = _relay("tcp", _tcp_echo())
    stop = threading.Event()
    port = _free_port()
    srv = serve_control(relay, "127.0.0.1", port, stop)
    yield relay, port
    stop.set()
    srv.close()
    relay.close()


@pytest.mark.parametrize(
    "line, error",
    [
        ('{"outage": "false"}', "outage must be true or false"),  # was taken as true
        ("[1, 2]", "a command is a JSON object"),  # killed the handler thread
        ("null", "a command is a JSON object"),
        ("not json", "not JSON"),
        ('{"delay_ms": 1e300}', "delay_ms must be a number in [0, 60000]"),
        ('{"delay_ms": "100"}', "delay_ms must be a number"),
        ('{"delay_ms": true}', "delay_ms must be a number"),
        ('{"rate_bps": 1e-300}', "rate_bps must be 0 (no cap) or at least 1000"),
        ('{"loss": 2}', "loss must be a number in [0, 1]"),
        ('{"set": "up"}', "set must be m2s, s2m or both"),
        ('{"burst": [0.1]}', "burst must be [P_GB, P_BG]"),
        ('{"dealy_ms": 100}', "unknown key"),
    ],
)
def test_the_control_port_refuses_bad_commands_and_keeps_serving(control_port, line, error):
    """Issue 15 finding 11: each bad line gets ok: false with the reason, changes nothing,
    and the same connection answers the next command."""
    _, port = control_port
    with socket.create_connection(("127.0.0.1", port), timeout=2) as s, s.makefile("rw") as fh:
        fh.write(line + "\n")
        fh.flush()
        reply = json.loads(fh.readline())
        assert reply["ok"] is False and error in reply["error"], reply
        fh.write('{"stats": true}\n')
        fh.flush()
        stats = json.loads(fh.readline())
        assert stats["m2s"]["outage"] is False and stats["m2s"]["delay_ms"] == 0.0


def test_a_control_line_without_end_is_cut_at_4_kb(control_port):
    relay, port = control_port
    with socket.create_connection(("127.0.0.1", port), timeout=2) as s, s.makefile("rw") as fh:
        fh.write("x" * 100_000)  # no newline: the handler reads 4 kB, answers and closes
        fh.flush()
        reply = json.loads(fh.readline())
        assert reply == {"ok": False, "error": "line longer than 4096"}
    assert control(port, {"set": "m2s", "delay_ms": 100}) == {"ok": True}  # the port lives on
    assert relay.stats()["m2s"]["delay_ms"] == pytest.approx(100.0)


def test_a_flood_of_udp_sources_evicts_them_not_the_real_client():
    """Issue 15 finding 6: 3 000 source ports in a second took a socket and a thread each,
    and the relay forwarded nothing more. Now at most MAX_UDP_PEERS, the least used evicted."""
    from telehaptic.netem.relay import MAX_UDP_PEERS

    sink = _udp_sink()
    relay, port = _relay("udp", sink.getsockname()[1])
    try:
        real = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        for i in range(20):  # the real client: a history of datagrams
            real.sendto(struct.pack("!I", i), ("127.0.0.1", port))
        flood, sources = [], set()
        for n_sent in range(1, 3001):
            f = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
            f.sendto(b"x", ("127.0.0.1", port))
            sources.add(f.getsockname()[1])  # a port closed below may come back: one client
            flood.append(f)
            if len(flood) % 200 == 0:  # keep this process's own descriptors few
                for g in flood:
                    g.close()
                flood = []
                # paced to what the relay has read: a datagram the kernel drops from a full
                # socket buffer (a busy machine) is no source the relay ever saw
                sent = 20 + n_sent
                wait_until(lambda: relay.stats()["m2s"]["packets_in"] >= sent, 10.0, "the relay reads the flood")  # noqa: B023 - called here, at once
        for g in flood:
            g.close()
        deadline = time.monotonic() + 5
        while relay.stats()["m2s"]["packets_in"] < 3020 and time.monotonic() < deadline:
            time.sleep(0.05)
        st = relay.stats()
        assert st["udp_clients"] == MAX_UDP_PEERS and len(sources) > 2 * MAX_UDP_PEERS
        # every client past the cap was evicted: each distinct port at least once, a reused
        # port once more for each time it came back after its eviction
        assert len(sources) + 1 - MAX_UDP_PEERS <= st["udp_evicted"] <= 3000 + 1 - MAX_UDP_PEERS
        assert ("127.0.0.1", real.getsockname()[1]) in relay._udp_peers  # never evicted: it is used
        real.sendto(struct.pack("!I", 999), ("127.0.0.1", port))  # still forwarded
        got = []
        try:
            while True:
                data = sink.recv(64)
                if len(data) == 4:
                    got.append(struct.unpack("!I", data)[0])
        except TimeoutError:
            pass
        assert got[-1] == 999 and got[:20] == list(range(20))
    finally:
        relay.close()


def _tcp_echo_many():
    srv = socket.socket()
    srv.bind(("127.0.0.1", 0))
    srv.listen(8)

    def serve(conn):
        with conn:
            while data := conn.recv(65536):
                conn.sendall(data)

    def run():
        while True:
            conn, _ = srv.accept()
            threading.Thread(target=serve, args=(conn,), daemon=True).start()

    threading.Thread(target=run, daemon=True).start()
    return srv.getsockname()[1]


def test_a_delay_held_by_one_connection_does_not_hold_the_next():
    """Issue 15 finding 6: 20 s of delay for a moment, then restored, left the link dead: the
    stream's order was kept per direction, so the connection Zenoh opens again once its
    lease is over queued behind the old one's held bytes. The order is per connection."""
    relay, port = _relay("tcp", _tcp_echo_many(), LinkParams(delay_s=0.05), LinkParams(delay_s=0.05))
    try:
        old = socket.create_connection(("127.0.0.1", port))
        relay.update("m2s", delay_s=20.0)
        old.sendall(b"held")
        wait_until(lambda: relay.stats()["m2s"]["bytes_in"] >= 4, 5.0, "the held bytes in the relay")
        relay.update("m2s", delay_s=0.05)
        new = socket.create_connection(("127.0.0.1", port))
        new.settimeout(5.0)
        started = time.monotonic()
        new.sendall(b"fresh")
        assert new.recv(16) == b"fresh" and time.monotonic() - started < 1.0
        old.settimeout(0.5)
        old.sendall(b"next")  # the old connection keeps its own order: behind its held bytes
        with pytest.raises(TimeoutError):
            old.recv(16)
    finally:
        relay.close()
