"""Real processes: a master and a slave that disagree on what passivity needs both end
with one line and exit status 2; agreeing ones run (tests/system/test_run.py)."""

import socket
import subprocess
import sys

import pytest

pytestmark = pytest.mark.system


def _port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.mark.parametrize(
    "slave_args, master_args, words",
    [
        (["--rate-hz", "20"], ["--rate-hz", "50"], "session.rate_hz"),
        (["--deadband", "relative:0.2"], ["--deadband", "constant:0.1"], "deadband"),
        (["--map", "map1"], ["--map", "map2"], "map is"),
    ],
)
def test_a_mismatched_pair_both_exit_2_with_one_line(slave_args, master_args, words):
    port = _port()
    exe = [sys.executable, "-m", "telehaptic"]
    session = ["--session", f"agree-{port}", "--time-limit", "20"]
    slave = subprocess.Popen(
        [*exe, "slave", *session, *slave_args, "--listen", f"tcp/127.0.0.1:{port}"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    master = subprocess.Popen(
        [*exe, "master", *session, *master_args, "--connect", f"tcp/127.0.0.1:{port}"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        for role, proc in (("slave", slave), ("master", master)):
            _, err = proc.communicate(timeout=40)
            assert proc.returncode == 2, (role, err)
            # what the role said it was doing (telehaptic.chatter), then the one line of the mismatch
            lines = err.strip().splitlines()
            said, last = lines[:-1], lines[-1]
            assert words in last and "does not agree" in last, (role, err)
            assert all(line.startswith(f"telehaptic {role}: ") for line in said) and len(said) <= 2, (role, err)
            assert "Traceback" not in err
    finally:
        for p in (slave, master):
            if p.poll() is None:
                p.kill()
