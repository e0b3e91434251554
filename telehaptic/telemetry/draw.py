"""The geometry of one flush, as columns (one `send_columns` per entity and batch): the
robot's footprints, and what the perception steps saw and concluded — sonar rays and hits,
the guidance, PRF's critical region and outline (eq. 2-9, 2-10), VFH+'s active window and
direction (eq. 2-19 ... 2-25). Runs in the recording's writer process, never in the loop."""

from __future__ import annotations

import math

import numpy as np
import rerun as rr

from telehaptic.common import vfh
from telehaptic.common.config import Config
from telehaptic.common.prf import lookahead_distance, stopping_distance
from telehaptic.common.sonar import SONAR_XY_M, sonar_points, to_world
from telehaptic.telemetry.layout import stadium
from telehaptic.telemetry.sinks import Fanout, time_point

COLOR_RAY, COLOR_RAY_HIT = [120, 120, 120, 90], [250, 170, 40, 200]
COLOR_ROBOT, COLOR_BELIEVED = [60, 130, 230, 160], [230, 150, 40, 110]


def log_footprints(
    rec: Fanout,
    times: rr.TimeColumn,
    radius_m: float,
    entity: str,
    poses: list[tuple[float, float, float]],
    rgba: list[int],
) -> None:
    """A footprint and a heading arrow per pose, on `entity` and `entity`/heading."""
    xy = np.array([(p[0], p[1]) for p in poses])
    phi = np.array([p[2] for p in poses])
    n = len(poses)
    r = radius_m
    idx = [times]
    rec.send_columns(
        entity,
        indexes=idx,
        columns=rr.Points2D.columns(positions=xy, radii=np.full(n, r), colors=np.tile(rgba, (n, 1))).partition([1] * n),
    )
    heading = np.stack([np.cos(phi), np.sin(phi)], axis=1) * r
    rec.send_columns(
        f"{entity}/heading",
        indexes=idx,
        columns=rr.Arrows2D.columns(origins=xy, vectors=heading).partition([1] * n),
    )


def log_perceptions(
    rec: Fanout, times: rr.TimeColumn, batch: list[tuple], cfg: Config, algorithm: str, timeline: str
) -> None:
    """The perception steps of one flush, as columns: one `send_columns` per entity."""
    idx = [times]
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
        if algorithm == "prf":
            p = cfg.prf
            l_crit = stopping_distance(speed_mps, p.a_max)  # eq. 2-9
            l_out = l_crit + lookahead_distance(speed_mps, p.t_ahead_s)  # eq. 2-10
            heading = phi if speed_mps >= 0.0 else phi + math.pi
            crit.append(stadium(x, y, heading, l_crit, p.r_pz_m))
            outline.append(stadium(x, y, heading, l_out, p.r_pz_m + p.d_min_m))
    n = len(batch)
    send = rec.send_columns
    send(
        "/map/sonar/rays",
        indexes=idx,
        # one (strips, 2, 2) array: Rerun's fast path, where a list of strips is converted one by one
        columns=rr.LineStrips2D.columns(strips=np.array(rays), colors=np.array(ray_colors, dtype=np.uint8)).partition(
            [16] * n
        ),
    )
    send(
        "/map/sonar/hits",
        indexes=idx,
        columns=rr.Points2D.columns(positions=np.concatenate(hits) if sum(hit_counts) else np.zeros((0, 2))).partition(
            hit_counts
        ),
    )
    send(
        "/map/guidance",
        indexes=idx,
        columns=rr.Arrows2D.columns(origins=np.array(guide_o), vectors=np.array(guide_v)).partition([1] * n),
    )
    if crit:
        for entity, strips in (("/map/prf/critical", crit), ("/map/prf/outline", outline)):  # stadiums of one size
            send(entity, indexes=idx, columns=rr.LineStrips2D.columns(strips=np.array(strips)).partition([1] * n))
    if algorithm == "vfh":
        log_vfh(rec, idx, batch, cfg, timeline)


def log_vfh(rec: Fanout, idx: list, batch: list[tuple], cfg: Config, timeline: str) -> None:
    """VFH+'s active window (its cells' certainty), direction gamma_c and histograms."""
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
            rec.set_time(timeline, **time_point(timeline, t_ns))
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
