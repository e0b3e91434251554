"""A raw-bytes fuzzer against the running processes: its own Zenoh session,
connected to the slave's and the master's endpoints, publishes hostile
payloads (bench.hostile, every kind) on both directions' frame keys while a
session runs. Neither process crashes, none is acted on, each is counted in
`rejected`, and the session still reaches the goal without a collision. The roles are
insecure, so that the fuzzer can join: the frames' own checks, beneath the link's."""

import json
import socket
import subprocess
import sys
import threading
import time
from collections import deque

import numpy as np
import pytest
import zenoh

from bench.hostile import ROLE_KINDS, hostile
from telehaptic.common.errors import WireError
from telehaptic.common.ports import DIRECTION, FRAMES
from telehaptic.common.wire import decode_frame
from telehaptic.link.transport import key
from telehaptic.link.zenoh_config import zenoh_config
from tests.waiting import wait_until

pytestmark = pytest.mark.system
STREAMS = FRAMES  # the frame keys, m2s_frame and s2m_frame


def _port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_fuzzing_the_running_roles(tmp_path):
    sp, mp, rp = _port(), _port(), _port()
    session = "fuzz"
    common = ["--map", "map1", "--delay-ms", "200", "--deadband", "relative:0.2", "--session", session, "--insecure"]
    log = open(tmp_path / "roles.log", "w")

    def run(*a):
        return subprocess.Popen([sys.executable, "-m", "telehaptic", *a], stdout=log, stderr=subprocess.STDOUT)

    procs = [
        run("netem", "--listen", f"tcp/127.0.0.1:{rp}", "--forward", f"tcp/127.0.0.1:{sp}", "--delay-ms", "200"),
        run("slave", *common, "--listen", f"tcp/127.0.0.1:{sp}", "--report", str(tmp_path / "slave.json")),
        run(
            "master",
            *common,
            "--listen",
            f"tcp/127.0.0.1:{mp}",
            "--connect",
            f"tcp/127.0.0.1:{rp}",
            "--report",
            str(tmp_path / "master.json"),
        ),
    ]
    z = zenoh.open(zenoh_config([], [f"tcp/127.0.0.1:{sp}", f"tcp/127.0.0.1:{mp}"]))
    seen = {s: deque(maxlen=200) for s in STREAMS}  # (arrival, payload) of the real streams

    ours: set[bytes] = set()  # what the fuzzer put (its own puts come back to it)

    def on_sample(smp, stream):
        data = smp.payload.to_bytes()
        if data in ours:
            return
        try:
            decode_frame(data, DIRECTION[stream])
        except WireError:
            return
        seen[stream].append((time.monotonic(), data))

    subs = [z.declare_subscriber(key(session, s), lambda smp, s=s: on_sample(smp, s)) for s in STREAMS]
    pubs = {s: z.declare_publisher(key(session, s), congestion_control=zenoh.CongestionControl.BLOCK) for s in STREAMS}
    sent: dict[str, list[float]] = {s: [] for s in STREAMS}  # when each hostile message left
    kinds_sent: dict[str, int] = {}
    rng = np.random.default_rng(7)
    stop = threading.Event()

    def fuzz():
        k = 0
        while not stop.wait(0.02):  # 50 a second on each key
            for stream in STREAMS:
                # a real message at least 1 s old: the receiver has it already, even through the relay
                old = [p for t, p in list(seen[stream]) if t < time.monotonic() - 1.0]
                if not old:
                    continue
                kind = ROLE_KINDS[k % len(ROLE_KINDS)]
                payload = hostile(kind, old[-1], DIRECTION[stream], rng)
                ours.add(payload)
                pubs[stream].put(payload)
                sent[stream].append(time.monotonic())
                kinds_sent[kind] = kinds_sent.get(kind, 0) + 1
            k += 1

    try:
        wait_until(lambda: all(seen[s] for s in STREAMS), 60.0, "the roles' frames on both keys")
        fuzzer = threading.Thread(target=fuzz)
        fuzzer.start()
        assert procs[1].wait(timeout=120) == 0  # the slave ended normally
        stop.set()
        fuzzer.join()
        time.sleep(0.5)  # the frames still in flight reach the master before its report
        procs[2].terminate()
        assert procs[2].wait(timeout=20) == 0  # so did the master (SIGTERM)
    finally:
        stop.set()
        for p in procs:
            if p.poll() is None:
                p.kill()
                p.wait()
        del subs
        z.close()
        log.close()
    slave = json.loads((tmp_path / "slave.json").read_text())
    master = json.loads((tmp_path / "master.json").read_text())
    assert slave["outcome"] == "reached_goal" and slave["collision"] is None
    assert sum(map(len, sent.values())) > 1000 and set(kinds_sent) == set(ROLE_KINDS)
    rejected = {"m2s_frame": slave["frames"]["rejected"], "s2m_frame": master["frames"]["rejected"]}
    # the receiver's loop ends at its last frame (it drains its inbox every tick until then):
    # what was sent after, while the slave tells its end, is never drained
    receiver_last = {"m2s_frame": seen["s2m_frame"][-1][0], "s2m_frame": seen["m2s_frame"][-1][0]}
    for stream, times in sent.items():
        live = sum(t < receiver_last[stream] for t in times)
        # every hostile frame that reached a live receiver was rejected
        assert live * 0.99 <= rejected[stream] <= len(times), (stream, live, len(times), rejected[stream])
    counts = {s: len(t) for s, t in sent.items()}
    print(f"hostile messages: {sum(counts.values())} {counts} by kind {kinds_sent}; rejected {rejected}")
