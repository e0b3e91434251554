"""The robot's world in pymunk: walls and obstacles from a map, the P3-DX body,
the sonar ring (its rays cast by `raycast.StaticScene`, checked against pymunk's
own queries in the tests) and collision detection.

The robot is a kinematic body placed each tick at the exactly integrated
pose (pymunk gives no contact response to a kinematic body against static
shapes, and a dynamic body driven by velocity sinks into them): a contact of
its circle with anything is a collision and ends the run.
"""

from __future__ import annotations

import math

import numpy as np
import pymunk

from telehaptic.common.config import RobotConfig, SonarConfig
from telehaptic.common.kinematics import Pose, integrate_unicycle
from telehaptic.common.maps import MapSpec
from telehaptic.common.sonar import N_SONARS, SONAR_HEADING_RAD, SONAR_XY_M, median_filter

from .fast import COLUMN_MEDIAN
from .raycast import StaticScene

_CAT_ROBOT, _CAT_WORLD = 0b01, 0b10
_WORLD_ONLY = pymunk.ShapeFilter(mask=_CAT_WORLD)
_BOUNDARY_RADIUS_M = 0.05


class World:
    """A map built in pymunk, with the robot in it."""

    def __init__(self, spec: MapSpec, robot: RobotConfig, sonar: SonarConfig, pose: Pose) -> None:
        self.spec = spec
        self.robot = robot
        self.sonar = sonar
        self.space = pymunk.Space()
        self._labels: dict[pymunk.Shape, str] = {}
        sb = self.space.static_body
        w, h = spec.size_m
        r = _BOUNDARY_RADIUS_M
        shapes: list[pymunk.Shape] = []
        # Boundary segments sit outside the rectangle so their surface is at exactly 0 and w/h.
        for a, b in (
            ((0 - r, -r), (w + r, -r)),
            ((w + r, -r), (w + r, h + r)),
            ((w + r, h + r), (-r, h + r)),
            ((-r, h + r), (-r, -r)),
        ):
            seg = pymunk.Segment(sb, a, b, r)
            self._labels[seg] = "boundary"
            shapes.append(seg)
        for i, wall in enumerate(spec.walls):
            seg = pymunk.Segment(sb, wall.start, wall.end, wall.thickness_m / 2.0)
            self._labels[seg] = f"wall {i}"
            shapes.append(seg)
        for i, c in enumerate(spec.circles):
            circ = pymunk.Circle(sb, c.radius_m, offset=c.center)
            self._labels[circ] = f"circle {i}"
            shapes.append(circ)
        for s in shapes:
            s.filter = pymunk.ShapeFilter(categories=_CAT_WORLD)
        self.body = pymunk.Body(body_type=pymunk.Body.KINEMATIC)
        self.shape = pymunk.Circle(self.body, robot.body_radius_m)
        self.shape.filter = pymunk.ShapeFilter(categories=_CAT_ROBOT, mask=_CAT_WORLD)
        self.space.add(*shapes, self.body, self.shape)
        offsets = (
            np.radians(np.linspace(-sonar.beam_width_deg / 2, sonar.beam_width_deg / 2, sonar.rays_per_beam))
            if sonar.rays_per_beam > 1
            else np.zeros(1)
        )
        angles = (SONAR_HEADING_RAD[:, None] + offsets[None, :]).reshape(-1)  # (16 * rays,)
        self._rays = sonar.rays_per_beam
        self._ray_dir_robot = np.stack([np.cos(angles), np.sin(angles)], axis=1)
        self._ray_origin_robot = np.repeat(SONAR_XY_M, sonar.rays_per_beam, axis=0)
        self.scene = StaticScene(spec, _BOUNDARY_RADIUS_M)
        self.pose = pose
        self._history: tuple[np.ndarray, ...] = ()  # the last readings, for sonar.median_window
        self._place(pose)

    def _place(self, pose: Pose) -> None:
        self.body.position = (pose.x_m, pose.y_m)
        self.body.angle = pose.phi_rad
        self.space.reindex_shapes_for_body(self.body)

    def sense(self, rng: np.random.Generator | None) -> np.ndarray:
        """The 16 sonar ranges: nearest hit across each beam's fan of rays, plus
        Gaussian noise from `rng`, clipped to [0, max range], then each sonar's median
        over its last sonar.median_window readings."""
        p = self.pose
        c, s = math.cos(p.phi_rad), math.sin(p.phi_rad)
        rot = np.array([[c, -s], [s, c]])
        origins = self._ray_origin_robot @ rot.T + np.array([p.x_m, p.y_m])
        hits = self.scene.cast(origins, self._ray_dir_robot @ rot.T, self.sonar.max_range_m)
        ranges = hits.reshape(N_SONARS, self._rays).min(axis=1)
        max_r = self.sonar.max_range_m
        if rng is not None and self.sonar.noise_std_m > 0.0:
            ranges = ranges + self.sonar.noise_std_m * rng.standard_normal(N_SONARS)
        filtered, self._history = median_filter(
            self._history, np.clip(ranges, 0.0, max_r), self.sonar.median_window, COLUMN_MEDIAN
        )
        return filtered

    def move(self, v_mps: float, omega_radps: float, dt_s: float) -> Pose:
        """Drive one tick along the exact arc and place the body there."""
        self.pose = integrate_unicycle(self.pose, v_mps, omega_radps, dt_s)
        self._place(self.pose)
        return self.pose

    def contact(self) -> str | None:
        """What the robot body touches, if anything."""
        hits = self.space.shape_query(self.shape)
        if not hits:
            return None
        return min(self._labels.get(h.shape, "?") for h in hits)

    def clearance_m(self) -> float:
        """Distance from the robot's body surface to the nearest obstacle."""
        info = self.space.point_query_nearest((self.pose.x_m, self.pose.y_m), float("inf"), _WORLD_ONLY)
        return (info.distance if info is not None else math.inf) - self.robot.body_radius_m
