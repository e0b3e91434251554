"""`python -m telehaptic.telemetry.writer`: a session's recording, in a process of its own.

telemetry.handoff starts it, in a process group of its own (a Ctrl-C meant for the session does
not cut its recording short), and writes the control loop's items to its standard input; it
answers on its standard output, which nothing else may print to (Rerun's own notices go to
standard error)."""

from __future__ import annotations

import os
import select
import sys
import time
from typing import IO, Any

from telehaptic.telemetry.handoff import RecorderSetup
from telehaptic.telemetry.pipe import read_message, write_message, yield_cpu

WRITE_PERIOD_S = 0.25  # what arrived in this long is logged as one batch
LIVE_LAG_S = 1.0  # a batch handed off longer ago than this goes to the file only


def writer_main(inp: IO[bytes], out: IO[bytes]) -> int:
    """The writer process: a setup, then batches until "close" (or the loop's process is gone).
    What arrives within WRITE_PERIOD_S is logged as one batch: a column per entity and batch,
    so fewer, longer columns cost Rerun less (CPU, and the file's size)."""
    first = read_message(inp)
    if first is None or first[0] != "setup":
        return 1
    writer = _Writer(first[1], out)
    due = time.monotonic() + WRITE_PERIOD_S
    while True:
        wait_s = max(0.0, due - time.monotonic()) if writer.held else None
        message: Any = read_message(inp) if select.select([inp], [], [], wait_s)[0] else ("wait",)
        if message is None or message[0] == "close" or time.monotonic() >= due:
            writer.log_held()
            due = time.monotonic() + WRITE_PERIOD_S
        if message is None:  # the session's process vanished: no half recording is left
            writer.recorder.close(whole=False)
            return 0
        if message[0] == "close":
            _answer(out, ("closed", writer.recorder.close(), writer.live_dropped))
            return 0
        if message[0] == "items":
            writer.hold(message[1], message[2])


class _Writer:
    """The writer process's state: its recorder and the items held for the next batch."""

    def __init__(self, setup: RecorderSetup, out: IO[bytes]) -> None:
        if setup.realtime:  # first: a policy is a thread's, and Rerun's threads inherit it
            yield_cpu()
        from telehaptic.telemetry.recorder import Recorder  # Rerun loads here, at that priority

        self.realtime, self.out = setup.realtime, out
        self.recorder = Recorder(setup)
        self.held: list[tuple] = []
        self.oldest_ns = 0  # when the oldest item held was handed off (monotonic, the loop's)
        self.live_dropped = 0
        self._said_failed = False

    def hold(self, sent_ns: int, items: list[tuple]) -> None:
        if not self.held:
            self.oldest_ns = sent_ns
        self.held.extend(items)

    def log_held(self) -> None:
        if self.held:
            behind = self.realtime and time.monotonic_ns() - self.oldest_ns > LIVE_LAG_S * 1e9
            live = not behind or not self.recorder.has_file()  # with no file, the view is the recording
            if not live and self.recorder.has_live():
                self.live_dropped += len(self.held)
            self.recorder.take(self.held, live)
            self.held = []
        if not self.recorder.enabled and not self._said_failed:
            self._said_failed = True
            _answer(self.out, ("failed",))


def _answer(out: IO[bytes], message: object) -> None:
    try:
        write_message(out, message)
    except OSError:
        pass  # the session's process is gone: no one to tell


def main() -> int:
    answers = os.fdopen(os.dup(1), "wb", buffering=0)
    requests = os.fdopen(0, "rb", buffering=0)
    os.dup2(2, 1)  # a stray print reaches the log, never the answers
    sys.stdout = sys.stderr
    try:
        return writer_main(requests, answers)
    except Exception as exc:  # noqa: BLE001 - one line; the session's process removes what is left
        print(f"telehaptic: the recording's writer failed ({type(exc).__name__}: {exc})", file=sys.stderr)
        return 1
    finally:
        answers.close()


if __name__ == "__main__":
    sys.exit(main())
