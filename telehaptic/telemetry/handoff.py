"""The control loop's side of a recording: a bounded queue, and a writer process that drains it.

The loop's calls (`tick`, `sent_frame`, `state`, `perception`) append a tuple to a list and
return; every SEND_PERIOD_NS of the session clock the loop pickles the list and writes it,
without waiting, down a pipe to `python -m telehaptic.telemetry.writer`, where every Rerun
call is made (telemetry.recorder) on another core and under another interpreter lock, at a
lower priority than the loops (`pipe.yield_cpu`). This process never loads Rerun, and no thread
of it but the loop touches the recording.

The hand-off is bounded (the pipe, then MAX_UNSENT_BYTES in the loop). A real-time loop never
waits for its recording: when the writer falls that far behind, items are dropped and counted
(`TelemetryEnd.dropped`, the summary's `telemetry`). A simulated session faster than real time waits for its writer
instead, so its recording is always whole. A writer behind real time by more than LIVE_LAG_S
logs to the file only: the live view drops (`live_dropped`), the file stays whole.
"""

from __future__ import annotations

import fcntl
import os
import select
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from telehaptic.chatter import SAY
from telehaptic.common.config import Config
from telehaptic.common.maps import MapSpec
from telehaptic.telemetry.pipe import (
    discard,
    encode_message,
    read_message,
    signals_held,
    temporary_path,
    unyield,
    write_message,
)

SEND_PERIOD_NS = 50_000_000  # a real-time loop hands off every 50 ms: pickling 50 ticks takes ~0.1 ms
SEND_ITEMS = 2000  # or when this many wait (a simulated session makes them fast)
PIPE_BYTES = 1 << 20  # the pipe to the writer, as large as Linux allows by default
MAX_UNSENT_BYTES = 16 << 20  # what a loop buffers beyond it (~10 s of PRF at 1 kHz) before it drops
CLOSE_WAIT_S = 30.0  # the writer's end, waited for at most this long
SIM_TIME, WALL_TIME = "sim_time", "wall_time"  # Rerun's timelines: the virtual clock, the wall clock


@dataclass(frozen=True)
class Sinks:
    """Where a recording goes: a file, a viewer's gRPC address, or both."""

    rrd_path: Path | None = None
    grpc_url: str | None = None


@dataclass(frozen=True)
class RecorderSetup:
    """What the writer process opens: the sinks, and what it draws the session with."""

    sinks: Sinks
    recording_id: str
    role: str
    cfg: Config
    spec: MapSpec
    timeline: str
    algorithm: str = "prf"
    with_map: bool = True
    realtime: bool = True  # the writer yields its core, and its live view may drop


@dataclass(frozen=True)
class TelemetryEnd:
    """How a recording ended: `recorded` when every sink asked for got the whole session
    that was queued; `dropped` items the loop could not queue (the writer fell 17 MB behind, ~10 s of a 1 kHz PRF slave;
    less when VFH+ perceives every tick: each perception carries its grid),
    `live_dropped` items only the file got (the writer ran more than LIVE_LAG_S behind)."""

    recorded: bool
    dropped: int = 0
    live_dropped: int = 0

    def as_dict(self) -> dict[str, Any]:
        return {"recorded": self.recorded, "dropped": self.dropped, "live_dropped": self.live_dropped}


class Telemetry:
    """One process's recording, as the control loop sees it: cheap calls that queue, and a
    hand-off every SEND_PERIOD_NS of the session clock (or SEND_ITEMS) made by the loop itself,
    so no other thread of the loop's process takes its interpreter lock."""

    def __init__(
        self,
        sinks: Sinks,
        recording_id: str,
        role: str,
        cfg: Config,
        spec: MapSpec,
        timeline: str,
        algorithm: str = "prf",
        with_map: bool = True,
        realtime: bool = True,
    ) -> None:
        self.role, self.path, self.realtime = role, sinks.rrd_path, realtime
        setup = RecorderSetup(sinks, recording_id, role, cfg, spec, timeline, algorithm, with_map, realtime)
        self._pending: list[tuple] = []
        self._unsent = bytearray()  # what the pipe did not take yet (a real-time loop never waits)
        self._next_send_ns: int | None = None
        self._last_state: int | None = None
        self._end: TelemetryEnd | None = None
        self.dropped = 0
        self.enabled = True
        try:
            self._proc = subprocess.Popen(
                [sys.executable, "-m", "telehaptic.telemetry.writer"],
                stdin=subprocess.PIPE,
                stdout=subprocess.PIPE,
                bufsize=0,
                # a group of its own: a Ctrl-C at the terminal stops the session, which then
                # closes the recording; the writer ends when its pipe does
                start_new_session=True,
            )
        except OSError as exc:  # no writer: no recording, and the session goes on
            self.enabled, self._end = False, TelemetryEnd(False)  # close() says so, and nothing else
            SAY.warning(f"telehaptic {role}: telemetry stopped (no writer: {exc}); the session goes on")
            return
        assert self._proc.stdin is not None and self._proc.stdout is not None
        self._to, self._from = self._proc.stdin, self._proc.stdout
        self._to_fd = self._to.fileno()
        try:  # room for ~1 s of a 1 kHz PRF role's items in the pipe itself
            fcntl.fcntl(self._to_fd, getattr(fcntl, "F_SETPIPE_SZ", 1031), PIPE_BYTES)
        except OSError:
            pass  # the system's default size: the loop's own buffer holds the rest
        try:
            write_message(self._to, ("setup", setup))
        except OSError:
            self._vanished()
        os.set_blocking(self._to_fd, not realtime)

    # --- called from the control loop -------------------------------------------------

    def tick(
        self,
        t_ns: int,
        values: dict[str, float],
        pose: tuple[float, float, float] | None = None,
        believed: tuple[float, float, float] | None = None,
    ) -> None:
        """A tick's scalars (entity -> value), on the slave the robot's pose, and on the master
        the pose the operator believes (master.step.MasterOutput.believed_pose). Hands the
        queue to the writer when its time (or size) has come."""
        if not self.enabled:
            return
        self._pending.append(("tick", t_ns, values, pose))
        if believed is not None:
            self._pending.append(("believed", t_ns, believed))
        if self._next_send_ns is None:  # half a period in: not on the ticks that perceive
            self._next_send_ns = t_ns + SEND_PERIOD_NS // 2
        if len(self._pending) >= SEND_ITEMS or (self.realtime and t_ns >= self._next_send_ns):
            self._next_send_ns = t_ns + SEND_PERIOD_NS
            self._hand_off()

    def sent_frame(self, key: str, t_ns: int, frame: bytes) -> None:
        """A frame left this process on link key `key`: the writer counts each part on its stream."""
        if self.enabled:
            self._pending.append(("frame", t_ns, key, frame))

    def state(self, t_ns: int, state: int) -> None:
        """The automaton's state; a text entry when it changes."""
        if self.enabled and state != self._last_state:
            self._last_state = state
            self._pending.append(("state", t_ns, state))

    def perception(self, t_ns: int, pose, ranges, speed_mps: float, guidance, vfh_result, vfh_state) -> None:
        """What one perception step saw and concluded (references only: all immutable)."""
        if self.enabled:
            self._pending.append(("perception", t_ns, pose, ranges, speed_mps, guidance, vfh_result, vfh_state))

    def close(self) -> TelemetryEnd:
        """Everything queued written, the sinks closed, the file renamed into place."""
        if self._end is not None:
            return self._end
        reply = None
        if self.enabled:
            if self.realtime:  # the loop has ended: what the writer has left is waited for now
                unyield(self._proc.pid)
            reply = self._finish()
            if reply is None and self.enabled:
                self._vanished()
        try:
            self._to.close()
        except OSError:
            pass  # the writer is gone: there is nothing more to tell it
        if reply is None and self._proc.poll() is None:
            self._proc.kill()  # it did not finish in CLOSE_WAIT_S: its recording is lost, not waited for
        self._proc.wait()
        self._from.close()
        if reply is None and self.path is not None:  # what a writer that ended early left
            discard(temporary_path(self.path, self._proc.pid))
        recorded = bool(reply and reply[1]) and self.dropped == 0
        self._end = TelemetryEnd(recorded, self.dropped, int(reply[2]) if reply else 0)
        if self._end.dropped or self._end.live_dropped:
            SAY.warning(
                f"telehaptic {self.role}: the recording's writer fell behind: {self._end.dropped} items dropped, "
                f"{self._end.live_dropped} not shown live (the file has them)"
            )
        return self._end

    def _finish(self) -> Any:
        """The rest down the pipe, "close", and the writer's answer within CLOSE_WAIT_S (None
        if none came: the writer ended or hung)."""
        try:
            os.set_blocking(self._to_fd, True)
            self._hand_off()
            with signals_held():  # the blocking hand-off left nothing unsent
                write_message(self._to, ("close",))
            deadline = time.monotonic() + CLOSE_WAIT_S
            while select.select([self._from], [], [], max(0.0, deadline - time.monotonic()))[0]:
                reply = read_message(self._from)
                if reply is None or reply[0] == "closed":
                    return reply
        except OSError:
            pass
        return None

    # --- the hand-off -------------------------------------------------------------------

    def _hand_off(self) -> None:
        """The queue pickled onto the pipe; what the pipe does not take now waits in the
        loop's buffer, which is bounded: past it, a real-time loop drops and counts. Signals
        wait while bytes move (a Ctrl-C between a write and its count would tear a message)."""
        with signals_held():
            items, self._pending = self._pending, []
            if items:
                if len(self._unsent) >= MAX_UNSENT_BYTES:
                    self.dropped += len(items)
                else:
                    self._unsent += encode_message(("items", time.monotonic_ns(), items))
            try:
                while self._unsent:
                    n = os.write(self._to_fd, self._unsent)
                    del self._unsent[:n]
            except BlockingIOError:
                pass  # the writer is behind: the rest goes with the next hand-off
            except OSError:  # the writer died: nothing more is queued
                self._vanished()
        self._hear()

    def _vanished(self) -> None:
        if self.enabled:
            self.enabled = False
            self._pending, self._unsent = [], bytearray()
            SAY.warning(f"telehaptic {self.role}: telemetry stopped (its writer process ended); the session goes on")

    def _hear(self) -> None:
        """The writer's word that every sink failed (it said why): queue nothing more."""
        if self.enabled and select.select([self._from], [], [], 0)[0]:
            message = read_message(self._from)
            if message is None:
                self._vanished()
            elif message[0] == "failed":
                self.enabled = False
                self._pending, self._unsent = [], bytearray()
