"""The pipe between a control loop and its recording's writer process (telemetry.handoff,
telemetry.writer): messages framed by their length, pickled (both ends are this program, the
pipe is the two processes' own); the writer's scheduling; its temporary file; and the signals a
hand-off holds while bytes move."""

from __future__ import annotations

import contextlib
import os
import pickle
import signal
import struct
import tempfile
import threading
from collections.abc import Iterator
from pathlib import Path
from typing import IO, Any

from telehaptic.files import is_device

WRITER_NICE = 10  # where SCHED_IDLE is not there
HELD_SIGNALS = (signal.SIGINT, signal.SIGTERM)
_HEADER = struct.Struct("<I")


def encode_message(message: object) -> bytes:
    """A message as it goes down the pipe: its length, then its pickle."""
    data = pickle.dumps(message, protocol=pickle.HIGHEST_PROTOCOL)
    return _HEADER.pack(len(data)) + data


def write_message(out: IO[bytes], message: object) -> None:
    out.write(encode_message(message))
    out.flush()


def _read_exactly(inp: IO[bytes], n: int) -> bytes:
    parts, left = [], n
    while left:
        part = inp.read(left)
        if not part:
            break
        parts.append(part)
        left -= len(part)
    return b"".join(parts)


def read_message(inp: IO[bytes]) -> Any:
    """The next message, or None at the end of the stream (the other side is gone). `inp` is
    unbuffered, so that `select` on it tells the truth."""
    head = _read_exactly(inp, _HEADER.size)
    if len(head) < _HEADER.size:
        return None
    (n,) = _HEADER.unpack(head)
    data = _read_exactly(inp, n)
    return pickle.loads(data) if len(data) == n else None


def temporary_path(path: Path, pid: int) -> Path:
    """Where writer `pid` writes the recording `path` until it is whole: beside it, then renamed
    onto it; for a device or a pipe (/dev/null, a FIFO) in the system's temporary folder, then
    copied into it."""
    if is_device(path):
        return Path(tempfile.gettempdir()) / f".telehaptic-{pid}.rrd.tmp"
    return path.with_name(f".{path.name}.{pid}.tmp")


def discard(tmp: Path) -> None:
    """A writer's temporary file removed, if there is one: a folder that could not be made
    (a file where it should be) holds none, and is no error here."""
    with contextlib.suppress(OSError):
        tmp.unlink(missing_ok=True)


def yield_cpu() -> None:
    """The calling thread (and the threads it starts) runs only on time no other task wants
    (SCHED_IDLE): a real-time writer takes nothing from the loops, nor from Zenoh's threads
    or the relay's, that they would run on. Where there is no SCHED_IDLE, nice WRITER_NICE."""
    try:
        os.sched_setscheduler(0, os.SCHED_IDLE, os.sched_param(0))
    except (AttributeError, OSError):
        os.nice(WRITER_NICE)


def unyield(pid: int) -> None:
    """Process `pid`'s threads back to ordinary scheduling (a policy is each thread's), where
    the OS allows it (root, CAP_SYS_NICE); else they finish at the priority they have."""
    try:
        tids = [int(t) for t in os.listdir(f"/proc/{pid}/task")]
    except OSError:
        tids = [pid]
    for tid in tids:
        try:
            os.sched_setscheduler(tid, os.SCHED_OTHER, os.sched_param(0))
            os.setpriority(os.PRIO_PROCESS, tid, 0)
        except (AttributeError, OSError):
            pass  # not permitted, or the thread ended


@contextlib.contextmanager
def signals_held() -> Iterator[None]:
    """SIGINT and SIGTERM that come within the block are acted on when it ends, as their own
    handlers would have. Python runs a handler in the main thread between two bytecodes, so a
    mask would not keep a Ctrl-C from landing between a write and its count; elsewhere no
    handler runs and nothing needs holding."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    caught: list[int] = []
    previous = {sig: signal.signal(sig, lambda got, _frame: caught.append(got)) for sig in HELD_SIGNALS}
    try:
        yield
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
        for got in caught:
            signal.raise_signal(got)
