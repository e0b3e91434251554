"""Telemetry: a session in Rerun, live (a viewer, the web viewer) and on disk.

Each process (the simulated session, or the slave and the master) owns one
`Telemetry`. The control loop only appends plain values to a queue (a few
microseconds a tick); a flusher thread drains it every FLUSH_PERIOD_S,
turns the scalars into columns (`send_columns`, one call per entity and
batch, not one per sample) and does the geometry of the sonar rays, the PRF
regions and the VFH+ cells there, off the loop's critical path.

Both roles of a distributed session log with the same recording id on the
wall clock (`wall_time`), so the viewer shows them as one recording and the
`run` (telehaptic.telemetry.recordings) merges their files into `session.rrd`; a simulated session logs on
its virtual clock (`sim_time`). A failure (no viewer, disk full) is reported
once and the session goes on without telemetry.

Entities (docs/viewer.md explains the panels):
  /map/walls, /map/obstacles, /map/goal, /map/start      static, from the map
  /map/robot (footprint), /map/robot/heading, /map/trail
  /map/operator_view, /map/operator_view/heading           where the operator believes the robot is:
                                                           the guidance's pose, tau old, with the
                                                           heading it acts on (operator.heading)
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
  /link/rtt_s                                              the round trip the master measures
                                                           from the echoes (distributed sessions)
  /automaton                                               state changes (text log)
"""

from __future__ import annotations

import math
import os
import tempfile
import threading
from collections import deque
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from telehaptic.chatter import SAY
from telehaptic.common import vfh
from telehaptic.common.automaton import State
from telehaptic.common.config import Config
from telehaptic.common.maps import MapSpec
from telehaptic.common.prf import lookahead_distance, stopping_distance
from telehaptic.common.sonar import SONAR_XY_M, sonar_points, to_world
from telehaptic.files import copy_into, is_device

APP = "telehaptic"
SIM_TIME, WALL_TIME = "sim_time", "wall_time"
FLUSH_PERIOD_S = 0.25
RATE_BIN_NS = 1_000_000_000  # packet and byte rates over 1 s bins
TRAIL_EVERY_NS = 100_000_000  # one trail point per 0.1 s,
TRAIL_LOG_NS = 1_000_000_000  # the trail so far logged once a second,
TRAIL_MAX_POINTS = 2000  # thinned to at most this many points

COLOR_RAY, COLOR_RAY_HIT, COLOR_HIT = [120, 120, 120, 90], [250, 170, 40, 200], [250, 120, 20]
COLOR_CRITICAL, COLOR_OUTLINE = [220, 50, 50], [240, 180, 60]
COLOR_GAMMA_C, COLOR_GUIDE = [40, 200, 120], [90, 140, 255]


@dataclass(frozen=True)
class Sinks:
    """Where a recording goes: a file, a viewer's gRPC address, or both."""

    rrd_path: Path | None = None
    grpc_url: str | None = None


def blueprint(spec: MapSpec) -> rrb.Blueprint:
    """The map view large, force and energy beside it, the histograms and rates below."""
    w, h = spec.size_m
    return rrb.Blueprint(
        rrb.Vertical(
            rrb.Horizontal(
                rrb.Spatial2DView(
                    origin="/map", name="map", visual_bounds=rrb.VisualBounds2D(x_range=[0, w], y_range=[0, h])
                ),
                rrb.Vertical(
                    rrb.TimeSeriesView(origin="/force", name="force F_s vs F_m (N)"),
                    rrb.TimeSeriesView(origin="/energy", name="channel energy (J)"),
                    rrb.TimeSeriesView(origin="/wave", name="wave variables"),
                    rrb.TextLogView(origin="/automaton", name="automaton"),
                ),
                column_shares=[3, 2],
            ),
            rrb.Horizontal(
                rrb.BarChartView(origin="/vfh/polar", name="VFH+ polar"),
                rrb.BarChartView(origin="/vfh/binary", name="binary"),
                rrb.BarChartView(origin="/vfh/masked", name="masked"),
                rrb.Tabs(
                    rrb.TimeSeriesView(origin="/robot", name="v, omega"),
                    rrb.TimeSeriesView(origin="/rates", name="packet and byte rates"),
                    rrb.TimeSeriesView(origin="/events", name="sent events"),
                    rrb.TimeSeriesView(origin="/loop", name="loop period (ms)"),
                ),
            ),
            row_shares=[3, 1],
        ),
        collapse_panels=True,
    )


# Series drawn side by side get colours that tell them apart at a glance (Rerun picks
# colours from the entity path, which gave F_s and F_m near-identical ones):
# the force the robot generates in orange, the force the operator feels in blue.
SERIES_STYLE: dict[str, tuple[str, tuple[int, int, int]]] = {
    "/force/F_s": ("F_s generated (slave)", (240, 130, 20)),
    "/force/F_m": ("F_m felt (master)", (40, 110, 230)),
}


def log_map(rec: rr.RecordingStream | _Fanout, spec: MapSpec) -> None:
    w, h = spec.size_m
    strips: list[list[list[float]]] = [[[0.0, 0.0], [w, 0.0], [w, h], [0.0, h], [0.0, 0.0]]]
    strips += [[list(x.start), list(x.end)] for x in spec.walls]
    rec.log(
        "/map/walls",
        rr.LineStrips2D(strips, radii=[0.02] + [x.thickness_m / 2 for x in spec.walls], colors=[200, 200, 200]),
        static=True,
    )
    if spec.circles:
        rec.log(
            "/map/obstacles",
            rr.Points2D(
                [c.center for c in spec.circles], radii=[c.radius_m for c in spec.circles], colors=[170, 170, 170]
            ),
            static=True,
        )
    rec.log(
        "/map/goal",
        rr.Points2D([spec.goal[:2]], radii=[spec.goal[2]], colors=[220, 40, 40, 120], labels=["goal"]),
        static=True,
    )
    rec.log("/map/start", rr.Points2D([spec.start[:2]], radii=[0.05], labels=["start"]), static=True)


def stadium(x_m: float, y_m: float, phi_rad: float, length_m: float, radius_m: float, n: int = 24) -> np.ndarray:
    """Outline of all points within radius_m of the segment of length_m along phi:
    the PRF critical region (eq. 2-9) and outline (eq. 2-10) in the world frame."""
    a = np.linspace(-math.pi / 2, math.pi / 2, n)
    front = np.stack([length_m + radius_m * np.cos(a), radius_m * np.sin(a)], axis=1)
    back = np.stack([-radius_m * np.cos(a), -radius_m * np.sin(a)], axis=1)
    pts = np.concatenate([front, back, front[:1]])
    return to_world(pts, x_m, y_m, phi_rad)


def time_point(timeline: str, t_ns: int) -> dict:
    """`set_time` keywords for one instant of the session clock."""
    if timeline == SIM_TIME:
        return {"duration": np.timedelta64(int(t_ns), "ns")}
    return {"timestamp": np.datetime64(int(t_ns), "ns")}


def time_column(timeline: str, times_ns) -> rr.TimeColumn:
    """The session clock as a column, for `send_columns`."""
    t = np.asarray(times_ns, dtype=np.int64)
    if timeline == SIM_TIME:
        return rr.TimeColumn(SIM_TIME, duration=t.astype("timedelta64[ns]"))
    return rr.TimeColumn(WALL_TIME, timestamp=t.astype("datetime64[ns]"))


class RateBins:
    """Packets and bytes per second of one stream, over fixed bins of the session clock."""

    def __init__(self, width_ns: int = RATE_BIN_NS) -> None:
        self.width_ns = width_ns
        self.start_ns: int | None = None
        self.packets = 0
        self.bytes = 0

    def _close_until(self, t_ns: int, out: list) -> None:
        while self.start_ns is not None and t_ns >= self.start_ns + self.width_ns:
            end = self.start_ns + self.width_ns
            scale = 1e9 / self.width_ns
            out.append((end, self.packets * scale, self.bytes * scale))
            self.start_ns, self.packets, self.bytes = end, 0, 0

    def add(self, t_ns: int, nbytes: int, out: list) -> None:
        self.advance(t_ns, out)
        self.packets += 1
        self.bytes += nbytes

    def advance(self, t_ns: int, out: list) -> None:
        """Close every bin that ended by t_ns into `out` as (end_ns, packets/s, bytes/s)."""
        if self.start_ns is None:
            self.start_ns = t_ns
        self._close_until(t_ns, out)


class _Fanout:
    """The same calls on one recording stream per sink (same recording id): a sink
    that fails (a viewer gone, a disk full) is dropped and reported once, and the
    others go on. Two streams cost the flusher thread twice the encoding, never the loop."""

    def __init__(self, recording_id: str, named_sinks: list[tuple[str, Any]], bp, report) -> None:
        self._report = report
        self._streams: list[tuple[str, rr.RecordingStream]] = []
        for name, sink in named_sinks:
            rec = rr.RecordingStream(APP, recording_id=recording_id)
            try:
                rec.set_sinks(sink, default_blueprint=bp)
                self._streams.append((name, rec))
            except Exception as exc:  # noqa: BLE001 - a sink that cannot open is reported; the others go on
                report(name, exc)

    def alive(self) -> bool:
        return bool(self._streams)

    def has(self, name: str) -> bool:
        return any(n == name for n, _ in self._streams)

    def __getattr__(self, method: str):
        def call(*args, **kwargs) -> None:
            for entry in list(self._streams):
                try:
                    getattr(entry[1], method)(*args, **kwargs)
                except Exception as exc:  # noqa: BLE001 - this sink is dropped, once
                    self._streams.remove(entry)
                    self._report(entry[0], exc)

        return call


class Telemetry:
    """One process's part of a session recording. The `tick`, `sent`, `state` and
    `perception` calls are cheap and safe from the control loop; all Rerun work
    happens on the flusher thread."""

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
    ) -> None:
        self.role, self.cfg, self.timeline, self.algorithm = role, cfg, timeline, algorithm
        self.enabled = False
        self._queue: deque = deque()
        self._wake = threading.Event()
        self._done = threading.Event()
        self._last_state: int | None = None
        self._rates: dict[str, RateBins] = {}
        self._trail: list[tuple[float, float]] = []
        self._trail_next_ns = 0
        self._trail_logged_ns: int | None = None
        self._last_t_ns = 0
        # the file is written beside its name and renamed at the end: whole or not at all
        self.path = sinks.rrd_path
        self._tmp = None if self.path is None else self.path.with_name(f".{self.path.name}.{os.getpid()}.tmp")
        self._into_device = self.path is not None and is_device(self.path)
        if self._into_device:  # /dev/null or a pipe: copied into at the end
            self._tmp = Path(tempfile.gettempdir()) / f".telehaptic-{os.getpid()}.rrd.tmp"
        named: list[tuple[str, Any]] = []
        if self._tmp is not None:
            try:
                self._tmp.parent.mkdir(parents=True, exist_ok=True)
                named.append((f"the file {self.path}", rr.FileSink(str(self._tmp))))
            except Exception as exc:  # noqa: BLE001 - reported once, the session goes on
                self._report(f"the file {self.path}", exc)
        if sinks.grpc_url is not None:
            named.append((f"the viewer at {sinks.grpc_url}", rr.GrpcSink(sinks.grpc_url)))
        self._rec = _Fanout(recording_id, named, blueprint(spec) if with_map else None, self._report)
        if with_map:
            log_map(self._rec, spec)
        self._rec.log(f"/loop/{role}_period_ms", rr.SeriesLines(names=f"{role} loop period"), static=True)
        for entity, (name, rgb) in SERIES_STYLE.items():
            self._rec.log(entity, rr.SeriesLines(names=name, colors=[rgb]), static=True)
        self.enabled = self._rec.alive()
        self._thread = threading.Thread(target=self._run, name=f"telemetry-{role}", daemon=True)
        self._thread.start()

    # --- called from the control loop -------------------------------------------------

    def tick(
        self,
        t_ns: int,
        values: dict[str, float],
        pose: tuple[float, float, float] | None = None,
        believed: tuple[float, float, float] | None = None,
    ) -> None:
        """A tick's scalars (entity -> value), on the slave the robot's pose, and on the master
        the pose the operator believes (master.step.MasterOutput.believed_pose)."""
        if self.enabled:
            self._queue.append(("tick", t_ns, values, pose))
            if believed is not None:
                self._queue.append(("believed", t_ns, believed))

    def sent(self, stream: str, t_ns: int, nbytes: int) -> None:
        """One packet of `stream` left this process."""
        if self.enabled:
            self._queue.append(("sent", t_ns, stream, nbytes))

    def state(self, t_ns: int, state: int) -> None:
        """The automaton's state; a text entry when it changes."""
        if self.enabled and state != self._last_state:
            self._last_state = state
            self._queue.append(("state", t_ns, state))

    def perception(
        self,
        t_ns: int,
        pose,
        ranges: np.ndarray,
        speed_mps: float,
        guidance,
        vfh_result: vfh.VfhResult | None,
        vfh_state: vfh.VfhState | None,
    ) -> None:
        """What one perception step saw and concluded (references only: all immutable)."""
        if self.enabled:
            self._queue.append(("perception", t_ns, pose, ranges, speed_mps, guidance, vfh_result, vfh_state))

    def close(self) -> bool:
        """Flush what is queued and close the sinks; the file gets its footer and its
        name. False (and no file) when telemetry failed on the way."""
        self._done.set()
        self._wake.set()
        self._thread.join()
        if self.enabled:
            try:
                self._log_trail(self._last_t_ns)
            except Exception as exc:  # noqa: BLE001 - a telemetry failure never ends the session
                self._fail(exc)
            self._rec.flush()
            self._rec.disconnect()
        file_ok = self._tmp is not None and self.path is not None and self._rec.has(f"the file {self.path}")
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
            try:
                self._tmp.unlink(missing_ok=True)
            except OSError:
                pass  # its folder could not be made: there is nothing to remove
        return file_ok or (self._tmp is None and self._rec.alive())

    # --- the flusher thread ---------------------------------------------------------------

    def _report(self, sink: str, exc: BaseException) -> None:
        text = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        SAY.warning(f"telehaptic {self.role}: telemetry stopped for {sink} ({text}); the session goes on")

    def _fail(self, exc: BaseException) -> None:
        """A failure of our own code (not of one sink): all telemetry stops, once."""
        if self.enabled:
            self.enabled = False
            self._queue.clear()
            self._report("every sink", exc)

    def _run(self) -> None:
        while True:
            finished = self._done.is_set()
            if self.enabled:
                try:
                    self._flush()
                except Exception as exc:  # noqa: BLE001 - reported once, the session goes on
                    self._fail(exc)
                if not self._rec.alive():
                    self.enabled = False
                    self._queue.clear()
            if finished:
                return
            self._wake.wait(FLUSH_PERIOD_S)

    def _time(self, t_ns: int) -> dict:
        return time_point(self.timeline, t_ns)

    def _column(self, times_ns: list[int]) -> rr.TimeColumn:
        return time_column(self.timeline, times_ns)

    def _scalars(self, entity: str, times_ns: list[int], values: list[float] | np.ndarray) -> None:
        self._rec.send_columns(
            entity,
            indexes=[self._column(times_ns)],
            columns=rr.Scalars.columns(scalars=np.asarray(values, dtype=float)),
        )

    def _flush(self) -> None:
        items = []
        while self._queue:
            items.append(self._queue.popleft())
        if not items:
            return
        poses_t, poses = [], []
        believed_t, believed = [], []
        events: dict[str, tuple[list, list]] = {}
        closed: dict[str, list] = {}  # stream -> rate bins closed in this batch
        perceptions: list[tuple] = []
        tick_t: list[int] = []
        tick_values: list[dict] = []
        for item in items:
            kind, t_ns = item[0], item[1]
            self._last_t_ns = max(self._last_t_ns, t_ns)
            if kind == "tick":
                tick_t.append(t_ns)
                tick_values.append(item[2])
                if item[3] is not None:
                    poses_t.append(t_ns)
                    poses.append(item[3])
            elif kind == "sent":
                stream, nbytes = item[2], item[3]
                ts, bs = events.setdefault(stream, ([], []))
                ts.append(t_ns)
                bs.append(nbytes)
                self._rates.setdefault(stream, RateBins()).add(t_ns, nbytes, closed.setdefault(stream, []))
            elif kind == "state":
                self._rec.set_time(self.timeline, **self._time(t_ns))
                state = State(int(item[2]))
                level = rr.TextLogLevel.WARN if state == State.UNSAFE else rr.TextLogLevel.INFO
                self._rec.log("/automaton", rr.TextLog(state.name.lower().replace("_", " "), level=level))
            elif kind == "perception":
                perceptions.append(item[1:])
            elif kind == "believed":
                believed_t.append(t_ns)
                believed.append(item[2])
        self._tick_series(tick_t, tick_values)
        if poses:
            self._log_poses(poses_t, poses)
        if believed:
            self._log_footprints("/map/operator_view", believed_t, believed, [230, 150, 40, 110])
        if perceptions:
            self._log_perceptions(perceptions)
        for stream, (ts, bs) in events.items():
            self._scalars(f"/events/{stream}_sent", ts, bs)
        for stream, bins in self._rates.items():  # streams that went quiet still close their bins
            bins.advance(self._last_t_ns, closed.setdefault(stream, []))
        for stream, out in closed.items():
            if out:
                ends = [e for e, _, _ in out]
                self._scalars(f"/rates/{stream}/packets_per_s", ends, [p for _, p, _ in out])
                self._scalars(f"/rates/{stream}/bytes_per_s", ends, [b for _, _, b in out])

    def _tick_series(self, times_ns: list[int], rows: list[dict]) -> None:
        """The ticks' scalars, one column per entity. A role's ticks all carry the same
        entities, so the rows become one array at C speed; mixed rows go one by one."""
        if not rows:
            return
        keys = rows[0].keys()
        if all(r.keys() == keys for r in rows):
            table = np.array([list(r.values()) for r in rows], dtype=float)
            for j, entity in enumerate(keys):
                self._scalars(entity, times_ns, table[:, j])
            return
        series: dict[str, tuple[list, list]] = {}
        for t_ns, row in zip(times_ns, rows, strict=True):
            for entity, value in row.items():
                ts, vs = series.setdefault(entity, ([], []))
                ts.append(t_ns)
                vs.append(value)
        for entity, (ts, vs) in series.items():
            self._scalars(entity, ts, vs)

    def _log_footprints(
        self, entity: str, times_ns: list[int], poses: list[tuple[float, float, float]], rgba: list[int]
    ) -> None:
        """A footprint and a heading arrow per pose, on `entity` and `entity`/heading."""
        xy = np.array([(p[0], p[1]) for p in poses])
        phi = np.array([p[2] for p in poses])
        n = len(poses)
        r = self.cfg.robot.body_radius_m
        idx = [self._column(times_ns)]
        self._rec.send_columns(
            entity,
            indexes=idx,
            columns=rr.Points2D.columns(positions=xy, radii=np.full(n, r), colors=np.tile(rgba, (n, 1))).partition(
                [1] * n
            ),
        )
        heading = np.stack([np.cos(phi), np.sin(phi)], axis=1) * r
        self._rec.send_columns(
            f"{entity}/heading",
            indexes=idx,
            columns=rr.Arrows2D.columns(origins=xy, vectors=heading).partition([1] * n),
        )

    def _log_poses(self, times_ns: list[int], poses: list[tuple[float, float, float]]) -> None:
        self._log_footprints("/map/robot", times_ns, poses, [60, 130, 230, 160])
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

    def _log_perceptions(self, batch: list[tuple]) -> None:
        """The perception steps of one flush, as columns: one `send_columns` per entity."""
        cfg = self.cfg
        times = [b[0] for b in batch]
        idx = [self._column(times)]
        arrow = 0.6
        rays: list = []
        ray_colors: list = []
        hits: list = []
        hit_counts: list = []
        guide_o: list = []
        guide_v: list = []
        crit, outline = [], []
        for _, pose, ranges, speed_mps, guidance, _, _ in batch:
            x, y, phi = pose.x_m, pose.y_m, pose.phi_rad
            ranges = np.asarray(ranges, dtype=float)
            origin = to_world(SONAR_XY_M, x, y, phi)
            end = to_world(sonar_points(np.minimum(ranges, cfg.sonar.max_range_m)), x, y, phi)
            seen = ranges < cfg.sonar.max_range_m
            rays.extend(np.stack([origin, end], axis=1))
            ray_colors.extend(COLOR_RAY_HIT if s else COLOR_RAY for s in seen)
            hits.append(end[seen])
            hit_counts.append(int(seen.sum()))
            guide_o.append((x, y))
            guide_v.append((arrow * math.cos(guidance.gamma_rad), arrow * math.sin(guidance.gamma_rad)))
            if self.algorithm == "prf":
                p = cfg.prf
                l_crit = stopping_distance(speed_mps, p.a_max)  # eq. 2-9
                l_out = l_crit + lookahead_distance(speed_mps, p.t_ahead_s)  # eq. 2-10
                heading = phi if speed_mps >= 0.0 else phi + math.pi
                crit.append(stadium(x, y, heading, l_crit, p.r_pz_m))
                outline.append(stadium(x, y, heading, l_out, p.r_pz_m + p.d_min_m))
        n = len(batch)
        send = self._rec.send_columns
        send(
            "/map/sonar/rays",
            indexes=idx,
            columns=rr.LineStrips2D.columns(strips=rays, colors=np.array(ray_colors, dtype=np.uint8)).partition(
                [16] * n
            ),
        )
        send(
            "/map/sonar/hits",
            indexes=idx,
            columns=rr.Points2D.columns(
                positions=np.concatenate(hits) if sum(hit_counts) else np.zeros((0, 2))
            ).partition(hit_counts),
        )
        send(
            "/map/guidance",
            indexes=idx,
            columns=rr.Arrows2D.columns(origins=np.array(guide_o), vectors=np.array(guide_v)).partition([1] * n),
        )
        if crit:
            send("/map/prf/critical", indexes=idx, columns=rr.LineStrips2D.columns(strips=crit).partition([1] * n))
            send("/map/prf/outline", indexes=idx, columns=rr.LineStrips2D.columns(strips=outline).partition([1] * n))
        if self.algorithm == "vfh":
            self._log_vfh(batch, idx)

    def _log_vfh(self, batch: list[tuple], idx: list) -> None:
        cfg, rec = self.cfg, self._rec
        centers, colors, counts, dir_o, dir_v, dir_counts = [], [], [], [], [], []
        for t_ns, pose, _, _, _, result, state in batch:
            cells = vfh.active_window(state.grid, pose.x_m, pose.y_m, cfg.vfh) if state is not None else None
            k = 0 if cells is None else len(cells.certainty)
            counts.append(k)
            if cells is not None and k:
                c = cells.certainty / float(cfg.vfh.certainty_max)
                centers.append(cells.xy)
                colors.append(np.stack([80 + 175 * c, 80 * (1 - c), 200 * (1 - c), np.full_like(c, 220)], axis=1))
            g = None if result is None else result.direction_rad  # gamma_c
            dir_counts.append(0 if g is None else 1)
            if g is not None:
                dir_o.append((pose.x_m, pose.y_m))
                dir_v.append((0.6 * math.cos(g), 0.6 * math.sin(g)))
            if result is not None:  # bar charts have no columnar form: one call each
                rec.set_time(self.timeline, **self._time(t_ns))
                rec.log("/vfh/polar", rr.BarChart(np.asarray(result.polar, dtype=np.float32)))
                rec.log("/vfh/binary", rr.BarChart(np.asarray(result.binary, dtype=np.uint8)))
                rec.log("/vfh/masked", rr.BarChart(np.asarray(result.masked, dtype=np.uint8)))
        half = cfg.vfh.cell_size_m / 2
        total = sum(counts)
        rec.send_columns(
            "/map/vfh/cells",
            indexes=idx,
            columns=rr.Boxes2D.columns(
                centers=np.concatenate(centers) if total else np.zeros((0, 2)),
                half_sizes=np.full((total, 2), half),
                colors=(np.concatenate(colors) if total else np.zeros((0, 4))).astype(np.uint8),
            ).partition(counts),
        )
        rec.send_columns(
            "/map/vfh/direction",
            indexes=idx,
            columns=rr.Arrows2D.columns(
                origins=np.array(dir_o).reshape(-1, 2), vectors=np.array(dir_v).reshape(-1, 2)
            ).partition(dir_counts),
        )
