import math

import numpy as np
import pymunk
import pytest

from telehaptic.common.kinematics import Pose
from telehaptic.common.maps import map_from_dict
from telehaptic.slave.raycast import StaticScene
from telehaptic.slave.world import World


def test_parity_with_pymunk_queries(cfg):
    """The numpy caster and pymunk's segment_query_first agree on random rays in map 3's shapes
    plus a slanted wall and a tiny circle."""
    from telehaptic.maps_io import load_map

    spec = load_map("map3", cfg.robot.body_radius_m)
    data = {
        "name": "p",
        "size_m": list(spec.size_m),
        "start": {"x": spec.start[0], "y": spec.start[1], "theta_deg": spec.start[2]},
        "goal": {"x": spec.goal[0], "y": spec.goal[1], "radius_m": spec.goal[2]},
        "walls": [{"from": list(w.start), "to": list(w.end), "thickness_m": w.thickness_m} for w in spec.walls]
        + [{"from": [6.0, 1.0], "to": [8.0, 1.7], "thickness_m": 0.3}],
        "circles": [{"center": list(c.center), "radius_m": c.radius_m} for c in spec.circles]
        + [{"center": [2.0, 8.0], "radius_m": 0.05}],
    }
    spec = map_from_dict(data, "p", cfg.robot.body_radius_m)
    world = World(spec, cfg.robot, cfg.sonar, Pose(*spec.start[:2], 0.0))
    rng = np.random.default_rng(11)
    n = 3000
    origins = rng.uniform(0.0, 10.0, size=(n, 2))
    angles = rng.uniform(-math.pi, math.pi, size=n)
    dirs = np.stack([np.cos(angles), np.sin(angles)], axis=1)
    ours = StaticScene(spec, 0.05).cast(origins, dirs, 3.0)
    flt = pymunk.ShapeFilter(mask=0b10)
    theirs = []
    for o, d in zip(origins, dirs, strict=True):
        hit = world.space.segment_query_first(tuple(o), tuple(o + 3.0 * d), 0.0, flt)
        theirs.append(3.0 if hit is None else hit.alpha * 3.0)
    assert ours == pytest.approx(np.array(theirs), abs=1e-6)
    assert (ours < 3.0).sum() > n // 4 and (ours == 0.0).sum() > 10  # hits, misses and starts inside
