"""What a recording looks like: the viewer's layout (the blueprint), the series' names and
colours, the map drawn once, and the PRF regions' outline."""

from __future__ import annotations

import math

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from telehaptic.common.maps import MapSpec
from telehaptic.common.sonar import to_world
from telehaptic.telemetry.sinks import Fanout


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


def log_map(rec: rr.RecordingStream | Fanout, spec: MapSpec) -> None:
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
