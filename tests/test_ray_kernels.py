"""The compiled ray casts (mjswarm.ray_kernels) answer as MuJoCo's own mj_multiRay and mj_ray do,
bit for bit: the oracle is MuJoCo, cast on the same obstacle model.

The poses are random over a 10.5 % field of boxes and cylinders (rotated pieces) with walls on
hills: rays from outside and inside geoms, tilted fans, vertical rays (the cylinders' flat
faces and the boxes' tops), zero-length rays and cut-offs that leave geoms out.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from mjswarm import ray_kernels
from mjswarm.obstacle_rays import (
    OBSTACLE_MASK,
    GeomColumns,
    compiled,
    obstacle_ray_xml,
    ray_geoms,
)
from mjswarm.scenario import default_scenario
from mjswarm.seeding import SeedStreams
from mjswarm.world.arena import build_world

FIELD = [
    "swarm.count=2",
    "world.obstacles.density=0.105",
    "world.terrain.kind='hills'",
    "world.terrain.height=4.0",
    "run.seed=7",
]


@pytest.fixture(scope="module")
def rays():
    """The obstacle ray model of a 10.5 % field on hills (its geoms, model and data)."""
    scenario = default_scenario(FIELD)
    world = build_world(scenario, SeedStreams(scenario.run.seed))
    model, data = compiled(*obstacle_ray_xml(world))
    return model, data, GeomColumns.of(model, data), world.terrain


def _origins(rng: np.random.Generator, n: int, model, data, terrain) -> np.ndarray:
    """Points over the region, a quarter of them inside or on the surface of a geom."""
    x0, y0, x1, y1 = terrain.region
    xy = np.column_stack([rng.uniform(x0 - 1, x1 + 1, n), rng.uniform(y0 - 1, y1 + 1, n)])
    z = np.asarray(terrain.height(xy[:, 0], xy[:, 1])) + rng.uniform(-0.2, 3.0, n)
    pts = np.column_stack([xy, z])
    inside = rng.integers(0, model.ngeom, n // 4)
    pts[: n // 4] = data.geom_xpos[inside] + rng.uniform(-0.5, 0.5, (n // 4, 3))
    return pts


def _fans(rng: np.random.Generator, n: int, k: int) -> np.ndarray:
    """(n, k, 3) ray vectors: level and tilted fans of varied length, some vertical, some zero."""
    ang = rng.uniform(-math.pi, math.pi, (n, 1)) + np.linspace(0, 2 * math.pi, k, endpoint=False)
    vec = np.stack([np.cos(ang), np.sin(ang), rng.normal(0, 0.3, (n, k))], axis=2)
    vec *= rng.uniform(0.2, 3.0, (n, k, 1))
    vec[::5, 0] = (0.0, 0.0, -1.0)
    vec[1::5, min(1, k - 1)] = (0.0, 0.0, 1.0)
    vec[2::7, min(2, k - 1)] = 0.0
    return vec


def test_fans_are_mj_multiRays(rays):
    model, data, g, terrain = rays
    rng = np.random.default_rng(1)
    n, k = 3000, 24
    origins, vec = _origins(rng, n, model, data, terrain), _fans(rng, n, k)
    cutoff = rng.choice([0.5, 3.0, 6.0, 40.0, 1e6], n)
    gid_mj, dist_mj = np.full((n, k), -1, np.int32), np.full((n, k), -1.0)
    for i in range(n):
        mujoco.mj_multiRay(
            model, data, origins[i], vec[i].ravel(), OBSTACLE_MASK, 1, -1,
            gid_mj[i], dist_mj[i], None, k, cutoff[i],
        )  # fmt: skip
    gid, dist = np.full((n, k), -1, np.intp), np.full((n, k), -1.0)
    every = np.arange(model.ngeom)
    ray_kernels.cast_fans(
        g.kind, g.pos, g.mat, g.size, g.rbound, np.array([0, len(every)]), every,
        np.zeros(n, np.intp), origins, vec, cutoff, gid, dist,
    )  # fmt: skip
    assert np.array_equal(dist, dist_mj)  # every bit
    assert np.array_equal(gid, gid_mj)
    kinds = model.geom_type[gid_mj[gid_mj >= 0]]
    assert (kinds == ray_kernels.BOX).sum() > 2000 and (kinds == ray_kernels.CYLINDER).sum() > 2000
    assert (dist_mj > cutoff[:, None]).sum() > 100  # hits past the cut-off are kept, as MuJoCo's


def test_segments_are_mj_rays(rays):
    model, data, g, terrain = rays
    rng = np.random.default_rng(2)
    m = 20000
    starts = _origins(rng, m, model, data, terrain)
    units = _fans(rng, m, 1)[:, 0]
    units[2::7] = (1.0, 0.0, 0.0)  # no zero vectors: mj_ray refuses them
    units /= np.linalg.norm(units, axis=1)[:, None]
    lengths = rng.choice([0.5, 2.0, 8.0, 30.0, 200.0], m) * rng.random(m)
    gid = np.zeros(1, np.int32)
    pairs = zip(starts, units, strict=True)
    hit = np.array([mujoco.mj_ray(model, data, p, u, OBSTACLE_MASK, 1, -1, gid) for p, u in pairs])
    every = np.arange(model.ngeom)
    blocked = ray_kernels.segments_blocked(
        g.kind, g.pos, g.mat, g.size, np.array([0, len(every)]), every,
        np.zeros(m, np.intp), starts, units, lengths,
    )  # fmt: skip
    assert np.array_equal(blocked, (hit >= 0) & (hit < lengths))
    assert 0.05 < blocked.mean() < 0.9
    none = ray_kernels.segments_blocked(
        g.kind, g.pos, g.mat, g.size, np.array([0, len(every)]), every,
        np.full(m, -1, np.intp), starts, units, lengths,
    )  # fmt: skip
    assert not none.any()  # a row of −1 tests nothing


def test_ray_geoms_keep_visible_obstacles_and_refuse_other_shapes():
    visible = mujoco.MjModel.from_xml_string(
        '<mujoco><worldbody><geom type="box" size="1 1 1" group="1"/>'
        '<geom type="cylinder" size="1 1" pos="4 0 0" group="1"/>'
        '<geom type="box" size="1 1 1" pos="8 0 0" group="1" rgba="1 1 1 0"/>'
        '<geom type="box" size="1 1 1" pos="12 0 0" group="0"/></worldbody></mujoco>'
    )
    assert np.array_equal(ray_geoms(visible), [0, 1])  # not the invisible one, not group 0
    sphere = mujoco.MjModel.from_xml_string(
        '<mujoco><worldbody><geom type="sphere" size="1" group="1"/></worldbody></mujoco>'
    )
    with pytest.raises(ValueError, match="boxes and cylinders"):
        ray_geoms(sphere)
