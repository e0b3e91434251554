"""Rerun recordings of a session, written after it from its series (off the
control loop entirely): the map, the robot's pose and trail, F_s generated
and F_m felt, the speed, each coder's sent events, and automaton state
changes as text. Both roles of a distributed session go into one recording.

This is the first part of the telemetry work: live streaming to a viewer,
sonar rays, the PRF field and the VFH+ histograms come with it.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from telehaptic.common.automaton import State
from telehaptic.common.maps import MapSpec

APP = "telehaptic"


def _blueprint(spec: MapSpec) -> rrb.Blueprint:
    w, h = spec.size_m
    return rrb.Blueprint(rrb.Horizontal(
        rrb.Spatial2DView(origin="/map", name="map", visual_bounds=rrb.VisualBounds2D(x_range=[0, w], y_range=[0, h])),
        rrb.Vertical(rrb.TimeSeriesView(origin="/force", name="force"),
                     rrb.TimeSeriesView(origin="/robot/speed", name="speed"),
                     rrb.TimeSeriesView(origin="/events", name="sent events"),
                     rrb.TextLogView(origin="/automaton", name="automaton")),
        column_shares=[3, 2]))


def _log_map(rec: rr.RecordingStream, spec: MapSpec) -> None:
    w, h = spec.size_m
    strips = [[[0, 0], [w, 0], [w, h], [0, h], [0, 0]]] + [[list(x.start), list(x.end)] for x in spec.walls]
    rec.log("/map/walls", rr.LineStrips2D(strips, radii=[0.02] + [x.thickness_m / 2 for x in spec.walls]), static=True)
    if spec.circles:
        rec.log("/map/obstacles", rr.Points2D([c.center for c in spec.circles],
                                              radii=[c.radius_m for c in spec.circles]), static=True)
    rec.log("/map/goal", rr.Points2D([spec.goal[:2]], radii=[spec.goal[2]], colors=[220, 40, 40]), static=True)
    rec.log("/map/start", rr.Points2D([spec.start[:2]], radii=[0.05]), static=True)


def write_recording(path: Path, spec: MapSpec, recording_id: str, t_s: np.ndarray, x: np.ndarray, y: np.ndarray,
                    state: np.ndarray, scalars: dict[str, tuple[np.ndarray, np.ndarray]],
                    events: dict[str, np.ndarray], body_radius_m: float) -> None:
    """`scalars[entity] = (times_s, values)`; `events[entity] = times_s` of sent packets."""
    rec = rr.RecordingStream(APP, recording_id=recording_id)
    rec.save(str(path), default_blueprint=_blueprint(spec))
    _log_map(rec, spec)
    n = len(t_s)
    if n:
        idx = [rr.TimeColumn("sim_time", duration=t_s), rr.TimeColumn("tick", sequence=np.arange(n))]
        rec.send_columns("/map/robot", indexes=idx,
                         columns=rr.Points2D.columns(positions=np.stack([x, y], axis=1),
                                                     radii=np.full(n, body_radius_m)).partition([1] * n))
        rec.log("/map/trail", rr.LineStrips2D([np.stack([x, y], axis=1)], radii=[0.01]), static=True)
    for entity, (times, values) in scalars.items():
        if len(times):
            rec.send_columns(entity, indexes=[rr.TimeColumn("sim_time", duration=np.asarray(times))],
                             columns=rr.Scalars.columns(scalars=np.asarray(values, dtype=float)))
    for entity, times in events.items():
        if len(times):
            rec.send_columns(entity, indexes=[rr.TimeColumn("sim_time", duration=np.asarray(times))],
                             columns=rr.Scalars.columns(scalars=np.ones(len(times))))
    prev = None
    for t, s in zip(t_s, state):
        if s != prev:
            rec.set_time("sim_time", duration=float(t))
            level = rr.TextLogLevel.WARN if s == State.UNSAFE else rr.TextLogLevel.INFO
            rec.log("/automaton", rr.TextLog(State(int(s)).name.lower().replace("_", " "), level=level))
            prev = s
    rec.flush()
    rec.disconnect()


def write_sim_recording(path: Path, spec: MapSpec, trace, recording_id: str, body_radius_m: float) -> None:
    t = np.asarray(trace.t_s)
    sent_s = t[np.asarray(trace.s2m_sent, dtype=bool)] if len(t) else t
    sent_m = t[np.asarray(trace.m2s_sent, dtype=bool)] if len(t) else t
    write_recording(path, spec, recording_id, t, np.asarray(trace.x_m), np.asarray(trace.y_m),
                    np.asarray(trace.state),
                    {"/force/F_s": (t, trace.force_s), "/force/F_m": (t, trace.force_m),
                     "/robot/speed": (t, trace.v_mps)},
                    {"/events/s2m_wave_sent": sent_s, "/events/m2s_wave_sent": sent_m}, body_radius_m)


def write_run_recording(path: Path, spec: MapSpec, slave: dict, master: dict | None, recording_id: str,
                        body_radius_m: float) -> None:
    s = slave["series"]
    t0 = s["t_ns"][0] if s["t_ns"] else 0
    ts = (np.asarray(s["t_ns"], dtype=float) - t0) / 1e9
    scalars = {"/force/F_s": (ts, s["force_s"]), "/robot/speed": (ts, s["v_mps"]),
               "/energy/backward_in_j": (ts, s["bwd_in_j"]), "/energy/forward_out_j": (ts, s["fwd_out_j"])}
    events = {"/events/s2m_wave_sent": ts[np.asarray(s["sent"], dtype=bool)]}
    if master is not None and master["series"]["t_ns"]:
        m = master["series"]
        tm = (np.asarray(m["t_ns"], dtype=float) - t0) / 1e9
        scalars.update({"/force/F_m": (tm, m["force_m"]), "/energy/forward_in_j": (tm, m["fwd_in_j"]),
                        "/energy/backward_out_j": (tm, m["bwd_out_j"])})
        events["/events/m2s_wave_sent"] = tm[np.asarray(m["sent"], dtype=bool)]
    write_recording(path, spec, recording_id, ts, np.asarray(s["x_m"]), np.asarray(s["y_m"]),
                    np.asarray(s["state"]), scalars, events, body_radius_m)
