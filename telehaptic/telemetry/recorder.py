"""Telemetry: a session in Rerun, live (a viewer, the web viewer) and on disk.

Each process (the simulated session, or the slave and the master) owns one
`telemetry.handoff.Telemetry`: the control loop only appends plain values (and the frames it
sent) to a bounded queue, and a writer process of its own (`Recorder`, here) takes them in
batches, counts each frame's parts by stream (wire.part_sizes), turns the scalars into
columns (`send_columns`, one call per entity and batch) and does the geometry of the sonar
rays, the PRF regions and the VFH+ cells, off the loop's core and its interpreter lock.

Both roles of a distributed session log with the same recording id on the wall clock
(`wall_time`), so the viewer shows them as one recording and `run` merges their files into
`session.rrd` (telemetry.recordings); a simulated session logs on its virtual clock
(`sim_time`). A failure (no viewer, disk full) is reported once and the session goes on.

Entities (docs/viewer.md explains the panels):
  /map/walls, /map/obstacles, /map/goal, /map/start      static, from the map
  /map/robot (footprint), /map/robot/heading, /map/trail
  /map/operator_view, /map/operator_view/heading           the guidance's pose, tau old (operator.heading)
  /map/sonar/rays, /map/sonar/hits                         measured ranges, noise and all
  /map/prf/critical, /map/prf/outline                      eq. 2-9, 2-10 at the current speed
  /map/vfh/cells, /map/vfh/direction                       active window c_ij; gamma_c
  /map/guidance                                            the automaton's gamma
  /vfh/polar, /vfh/binary, /vfh/masked                     eq. 2-19, 2-20, 2-25 (bar charts)
  /force/F_s, /force/F_m                                   generated vs felt
  /wave/u_m, /wave/u_s, /wave/v_s, /wave/v_m               eq. 3-7, both sides
  /robot/v_cmd, /robot/v, /robot/omega_cmd, /robot/omega
  /events/<stream>_sent                                    one point (its bytes) per packet
  /rates/<stream>/packets_per_s, /rates/<stream>/bytes_per_s
  /energy/...                                              eq. 3-18
  /loop/<role>_period_ms                                   distributed sessions
  /link/rtt_s                                              the master's round trip (its echoes)
  /automaton                                               state changes (text log)
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import rerun as rr

from telehaptic.chatter import SAY
from telehaptic.common.automaton import State
from telehaptic.common.ports import DIRECTION, STREAMS_OF
from telehaptic.common.wire import part_sizes
from telehaptic.files import copy_into, is_device
from telehaptic.telemetry.draw import COLOR_BELIEVED, COLOR_ROBOT, log_footprints, log_perceptions
from telehaptic.telemetry.handoff import RecorderSetup
from telehaptic.telemetry.layout import SERIES_STYLE, blueprint, log_map
from telehaptic.telemetry.pipe import discard, temporary_path
from telehaptic.telemetry.sinks import Fanout, RateBins, time_column, time_point

TRAIL_EVERY_NS = 100_000_000  # one trail point per 0.1 s,
TRAIL_LOG_NS = 1_000_000_000  # the trail so far logged once a second,
TRAIL_MAX_POINTS = 2000  # thinned to at most this many points


@dataclass
class _Batch:
    """One flush's items by kind, as columns."""

    tick_t: list[int] = field(default_factory=list)
    tick_values: list[dict] = field(default_factory=list)
    poses_t: list[int] = field(default_factory=list)
    poses: list[tuple[float, float, float]] = field(default_factory=list)
    believed_t: list[int] = field(default_factory=list)
    believed: list[tuple[float, float, float]] = field(default_factory=list)
    events: dict[str, tuple[list, list]] = field(default_factory=dict)
    closed: dict[str, list] = field(default_factory=dict)  # stream -> rate bins closed in this batch
    perceptions: list[tuple] = field(default_factory=list)


class Recorder:
    """One process's part of a session recording, in its telemetry writer (telemetry.handoff
    hands it what the control loop queued, in batches): every Rerun call is made here."""

    def __init__(self, setup: RecorderSetup) -> None:
        self.role, self.cfg, self.timeline = setup.role, setup.cfg, setup.timeline
        self.algorithm = setup.algorithm
        self.enabled = False
        self._rates: dict[str, RateBins] = {}
        self._trail: list[tuple[float, float]] = []
        self._trail_next_ns = 0
        self._trail_logged_ns: int | None = None
        self._last_t_ns = 0
        # the file is written beside its name and renamed at the end: whole or not at all
        sinks, spec = setup.sinks, setup.spec
        self.path = sinks.rrd_path
        self._tmp = None if self.path is None else temporary_path(self.path, os.getpid())
        self._into_device = self.path is not None and is_device(self.path)  # copied into at the end
        named: list[tuple[str, Any, bool]] = []
        if self._tmp is not None:
            try:
                self._tmp.parent.mkdir(parents=True, exist_ok=True)
                named.append((f"the file {self.path}", rr.FileSink(str(self._tmp)), False))
            except Exception as exc:  # noqa: BLE001 - reported once, the session goes on
                self._report(f"the file {self.path}", exc)
        if sinks.grpc_url is not None:
            named.append((f"the viewer at {sinks.grpc_url}", rr.GrpcSink(sinks.grpc_url), True))
        bp = blueprint(spec) if setup.with_map else None
        self._rec = Fanout(setup.recording_id, named, bp, self._report)
        if setup.with_map:
            log_map(self._rec, spec)
        self._rec.log(f"/loop/{self.role}_period_ms", rr.SeriesLines(names=f"{self.role} loop period"), static=True)
        for entity, (name, rgb) in SERIES_STYLE.items():
            self._rec.log(entity, rr.SeriesLines(names=name, colors=[rgb]), static=True)
        self.enabled = self._rec.alive()

    def has_file(self) -> bool:
        """Whether the file still receives the session."""
        return self.enabled and self.path is not None and self._rec.has(f"the file {self.path}")

    def has_live(self) -> bool:
        """Whether a viewer still receives the session live."""
        return self.enabled and self._rec.has_live()

    def take(self, items: list[tuple], live: bool = True) -> None:
        """One batch of the control loop's items (telemetry.handoff's kinds), logged; with
        `live` False only to the file (the writer is behind real time)."""
        if not self.enabled:
            return
        self._rec.lossless_only = not live
        try:
            self._flush(items)
        except Exception as exc:  # noqa: BLE001 - reported once, the session goes on
            self._fail(exc)
        finally:
            self._rec.lossless_only = False
        if not self._rec.alive():
            self.enabled = False

    def close(self, whole: bool = True) -> bool:
        """Close the sinks; the file gets its footer and its name. False (and no file) when
        telemetry failed on the way, or when the session's process vanished (`whole` False)."""
        if self.enabled:
            try:
                self._log_trail(self._last_t_ns)
            except Exception as exc:  # noqa: BLE001 - a telemetry failure never ends the session
                self._fail(exc)
            self._rec.flush()
            self._rec.disconnect()
        file_ok = whole and self._tmp is not None and self.path is not None and self._rec.has(f"the file {self.path}")
        if file_ok and self._tmp is not None and self.path is not None:
            try:
                if self._into_device:  # /dev/null or a pipe: its bytes, not a rename onto it
                    copy_into(self._tmp, self.path)
                else:
                    os.replace(self._tmp, self.path)
            except OSError as exc:
                self._report(f"the file {self.path}", exc)
                file_ok = False
        if not file_ok and self._tmp is not None:
            discard(self._tmp)
        return file_ok or (whole and self._tmp is None and self._rec.alive())

    def _report(self, sink: str, exc: BaseException) -> None:
        text = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        SAY.warning(f"telehaptic {self.role}: telemetry stopped for {sink} ({text}); the session goes on")

    def _fail(self, exc: BaseException) -> None:
        """A failure of our own code (not of one sink): all telemetry stops, once."""
        if self.enabled:
            self.enabled = False
            self._report("every sink", exc)

    def _time(self, t_ns: int) -> dict:
        return time_point(self.timeline, t_ns)

    def _column(self, times_ns: list[int]) -> rr.TimeColumn:
        return time_column(self.timeline, times_ns)

    def _scalars(self, entity: str, times: rr.TimeColumn, values: list[float] | np.ndarray) -> None:
        self._rec.send_columns(
            entity,
            indexes=[times],
            columns=rr.Scalars.columns(scalars=np.asarray(values, dtype=float)),
        )

    def _flush(self, items: list[tuple]) -> None:
        if not items:
            return
        batch = self._collect(items)
        self._tick_series(batch.tick_t, batch.tick_values)
        radius = self.cfg.robot.body_radius_m
        if batch.poses:
            self._log_poses(batch.poses_t, batch.poses)
        if batch.believed:
            believed_t = self._column(batch.believed_t)
            log_footprints(self._rec, believed_t, radius, "/map/operator_view", batch.believed, COLOR_BELIEVED)
        if batch.perceptions:
            times = self._column([p[0] for p in batch.perceptions])
            log_perceptions(self._rec, times, batch.perceptions, self.cfg, self.algorithm, self.timeline)
        for stream, (ts, bs) in batch.events.items():
            self._scalars(f"/events/{stream}_sent", self._column(ts), bs)
        for stream, bins in self._rates.items():  # streams that went quiet still close their bins
            bins.advance(self._last_t_ns, batch.closed.setdefault(stream, []))
        for stream, out in batch.closed.items():
            if out:
                ends = self._column([e for e, _, _ in out])
                self._scalars(f"/rates/{stream}/packets_per_s", ends, [p for _, p, _ in out])
                self._scalars(f"/rates/{stream}/bytes_per_s", ends, [b for _, _, b in out])

    def _collect(self, items: list[tuple]) -> _Batch:
        """The queue's items sorted by kind into columns; a state change is logged at once."""
        batch = _Batch()
        for item in items:
            kind, t_ns = item[0], item[1]
            self._last_t_ns = max(self._last_t_ns, t_ns)
            if kind == "tick":
                batch.tick_t.append(t_ns)
                batch.tick_values.append(item[2])
                if item[3] is not None:
                    batch.poses_t.append(t_ns)
                    batch.poses.append(item[3])
            elif kind == "frame":  # each part a packet of its stream (wave first, as on the wire)
                for stream, nbytes in zip(STREAMS_OF[DIRECTION[item[2]]], part_sizes(item[3]), strict=True):
                    if nbytes is None:
                        continue
                    ts, bs = batch.events.setdefault(stream, ([], []))
                    ts.append(t_ns)
                    bs.append(nbytes)
                    self._rates.setdefault(stream, RateBins()).add(t_ns, nbytes, batch.closed.setdefault(stream, []))
            elif kind == "state":
                self._rec.set_time(self.timeline, **self._time(t_ns))
                state = State(int(item[2]))
                level = rr.TextLogLevel.WARN if state == State.UNSAFE else rr.TextLogLevel.INFO
                self._rec.log("/automaton", rr.TextLog(state.name.lower().replace("_", " "), level=level))
            elif kind == "perception":
                batch.perceptions.append(item[1:])
            elif kind == "believed":
                batch.believed_t.append(t_ns)
                batch.believed.append(item[2])
        return batch

    def _tick_series(self, times_ns: list[int], rows: list[dict]) -> None:
        """The ticks' scalars, one column per entity. A role's ticks all carry the same
        entities, so the rows become one array at C speed; mixed rows go one by one."""
        if not rows:
            return
        keys = rows[0].keys()
        if all(r.keys() == keys for r in rows):
            table = np.array([list(r.values()) for r in rows], dtype=float)
            times = self._column(times_ns)  # one column for all the ticks' series
            for j, entity in enumerate(keys):
                self._scalars(entity, times, table[:, j])
            return
        series: dict[str, tuple[list, list]] = {}
        for t_ns, row in zip(times_ns, rows, strict=True):
            for entity, value in row.items():
                ts, vs = series.setdefault(entity, ([], []))
                ts.append(t_ns)
                vs.append(value)
        for entity, (ts, vs) in series.items():
            self._scalars(entity, self._column(ts), vs)

    def _log_poses(self, times_ns: list[int], poses: list[tuple[float, float, float]]) -> None:
        log_footprints(
            self._rec, self._column(times_ns), self.cfg.robot.body_radius_m, "/map/robot", poses, COLOR_ROBOT
        )
        for t, (x, y, _) in zip(times_ns, poses, strict=True):
            if t >= self._trail_next_ns:
                self._trail.append((x, y))
                self._trail_next_ns = t + TRAIL_EVERY_NS
            if self._trail_logged_ns is None or t >= self._trail_logged_ns + TRAIL_LOG_NS:
                self._log_trail(t)

    def _log_trail(self, t_ns: int) -> None:
        if len(self._trail) < 2:
            return
        self._trail_logged_ns = t_ns
        step = -(-len(self._trail) // TRAIL_MAX_POINTS)
        pts = self._trail[::step] + ([self._trail[-1]] if (len(self._trail) - 1) % step else [])
        self._rec.set_time(self.timeline, **self._time(t_ns))
        self._rec.log("/map/trail", rr.LineStrips2D([pts], radii=[0.01], colors=[60, 130, 230]))
