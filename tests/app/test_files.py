"""telehaptic/files.py: results are written whole or not at all, and a device or a pipe
named as the output is written in place, never replaced by a rename."""

import os
import stat
import subprocess
import sys
import threading

import pytest

from telehaptic.files import is_device, write_atomically


@pytest.fixture
def null_device(tmp_path):
    """A private /dev/null (a character device 1:3): a rename onto it would make it a file."""
    if os.geteuid() != 0:
        pytest.skip("making a device node needs root")
    node = tmp_path / "null"
    os.mknod(node, stat.S_IFCHR | 0o666, os.makedev(1, 3))
    return node


def test_a_device_named_as_the_json_stays_a_device(null_device):
    """As root, `sim --json /dev/null` replaced /dev/null with a regular file (tmux, whose
    daemon opens it, then failed: "No such device")."""
    write_atomically(str(null_device), '{"a": 1}\n')
    assert stat.S_ISCHR(os.stat(null_device).st_mode) and is_device(null_device)


def test_a_named_pipe_gets_the_text_and_stays_a_pipe(tmp_path):
    fifo = tmp_path / "out.fifo"
    os.mkfifo(fifo)
    got: list[str] = []
    reader = threading.Thread(target=lambda: got.append(fifo.read_text()), daemon=True)
    reader.start()
    write_atomically(str(fifo), "whole\n")
    reader.join(5.0)
    if reader.is_alive():  # nothing came down the pipe: let the reader go
        os.close(os.open(fifo, os.O_WRONLY | os.O_NONBLOCK))
    assert got == ["whole\n"] and stat.S_ISFIFO(os.stat(fifo).st_mode)


def test_a_regular_file_is_still_replaced_whole(tmp_path):
    out = tmp_path / "r.json"
    out.write_text("old")
    write_atomically(str(out), "new\n")
    assert out.read_text() == "new\n" and not is_device(out)
    assert [p.name for p in tmp_path.iterdir()] == ["r.json"]  # no temporary left beside it


def test_a_recording_sent_to_a_device_leaves_it_a_device(null_device, tmp_path):
    r = subprocess.run(
        [sys.executable, "-m", "telehaptic", "sim", "--time-limit", "2", "--rrd", str(null_device), "--json", "-"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert r.returncode in (0, 1), r.stderr  # the time limit: exit 1, the session's data kept
    assert stat.S_ISCHR(os.stat(null_device).st_mode)
    assert not list(tmp_path.glob(".*.tmp"))
