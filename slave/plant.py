"""The robot in its world, as both drivers run it: where it starts, how it moves,
what it measures of its run, and when the run is over.

This is the plant the slave node controls (on real hardware: the motor drivers
and the odometry); no control decision is taken here.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from telehaptic.common.config import Config
from telehaptic.common.kinematics import Pose
from telehaptic.common.maps import MapSpec
from telehaptic.common.outcome import COLLIDED, REACHED_GOAL, TIMED_OUT

from .world import World


@dataclass(frozen=True)
class SessionRngs:
    """The generators of one session, from its seed (one SeedSequence spawns them all),
    so that a simulated and a distributed session of the same seed start alike."""

    start: np.random.Generator
    sonar: np.random.Generator
    m2s: np.random.Generator
    s2m: np.random.Generator
    epoch: np.random.Generator

    @classmethod
    def of(cls, seed: int) -> SessionRngs:
        return cls(*(np.random.default_rng(s) for s in np.random.SeedSequence(seed).spawn(5)))


def start_pose(spec: MapSpec, cfg: Config, rng: np.random.Generator) -> Pose:
    """The map's start, perturbed by up to start_jitter_m and start_jitter_deg."""
    r = cfg.session.start_jitter_m * math.sqrt(rng.random())
    a = 2.0 * math.pi * rng.random()
    dphi = math.radians(cfg.session.start_jitter_deg) * (2.0 * rng.random() - 1.0)
    return Pose(spec.start[0] + r * math.cos(a), spec.start[1] + r * math.sin(a), spec.start_theta_rad + dphi)


class Plant:
    """The world and the run's measurements: path length, clearance, the end."""

    def __init__(self, spec: MapSpec, cfg: Config, rng_start: np.random.Generator) -> None:
        self.spec = spec
        self.world = World(spec, cfg.robot, cfg.sonar, start_pose(spec, cfg, rng_start))
        self.path_length_m = 0.0
        self.min_clearance_m = self.world.clearance_m()
        self.outcome = TIMED_OUT
        self.collision: dict[str, Any] | None = None

    @property
    def pose(self) -> Pose:
        return self.world.pose

    def move(self, v_mps: float, omega_radps: float, dt_s: float) -> Pose:
        before = self.world.pose
        new = self.world.move(v_mps, omega_radps, dt_s)
        self.path_length_m += math.hypot(new.x_m - before.x_m, new.y_m - before.y_m)
        self.min_clearance_m = min(self.min_clearance_m, self.world.clearance_m())
        return new

    def ended(self, time_s: float) -> bool:
        """After a move at `time_s`: a contact (collision) or the goal ends the run."""
        pose = self.world.pose
        hit = self.world.contact()
        if hit is not None:
            self.outcome = COLLIDED
            self.collision = {
                "time_s": round(time_s, 6),
                "x_m": round(pose.x_m, 4),
                "y_m": round(pose.y_m, 4),
                "hit": hit,
            }
            return True
        gx, gy, radius = self.spec.goal
        if math.hypot(pose.x_m - gx, pose.y_m - gy) <= radius:
            self.outcome = REACHED_GOAL
            return True
        return False
