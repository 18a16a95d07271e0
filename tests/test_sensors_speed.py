"""The fast sensing paths perceive exactly what casting against the whole obstacle model does.

Obstacle fans cast against the geoms of a spatial tile of the obstacle model
(mjswarm.ray_tiles.RayTiles), line-of-sight segments are culled by obstacle footprints
(FootprintGrid) and cast against segment tiles, and every sensor is vectorised over the robots.
These tests compare each path with the plain one (``tile_size=None, segment_tile_size=None``:
every ray against every geom) on random poses near walls and tile borders, under sensor
faults, and in a run. tests/test_ray_kernels.py checks the casts themselves against MuJoCo's.
"""

from __future__ import annotations

import copy
import dataclasses
import math

import mujoco
import numpy as np
import pytest

from mjswarm import ray_kernels
from mjswarm.obstacle_rays import OBSTACLE_MASK
from mjswarm.ray_tiles import (
    SEGMENT_TILE_SIZE,
    TILE_SIZE,
    FootprintGrid,
    RayTiles,
    geom_footprints,
)
from mjswarm.scenario import default_scenario
from mjswarm.sensor_geometry import row_norms
from mjswarm.sensors import SENSOR_HEIGHT, SensorHealth, Sensors
from mjswarm.sim import Simulation
from tests.helpers import ConstantWheels

FIELD = [
    "swarm.count=40",
    "swarm.start='random'",
    "world.obstacles.density=0.105",
    "world.terrain.kind='hills'",
    "world.terrain.height=4.0",
    "sensors.slope_limit=12.0",
    "run.seed=3",
]


@pytest.fixture(scope="module")
def field_sim() -> Simulation:
    """40 robots in a 10.5 % obstacle field on hills, with walls (not run)."""
    return Simulation(
        default_scenario(FIELD), controller_factory=lambda i, s, d, r: ConstantWheels(3.0, 4.0)
    )


def _sensors(sim: Simulation, seed: int, **tiling) -> Sensors:
    rngs = [np.random.default_rng([seed, i]) for i in range(sim.n)]
    return Sensors(sim.world, sim.model, sim.data, sim.scenario.sensors, rngs, **tiling)


def _random_poses(rng: np.random.Generator, n: int, size: float, tile: float, terrain):
    """Sensor origins (n, 3) m and chassis rotations (n, 3, 3): a third anywhere in (and just
    outside) the region, a third hugging the walls, a third on tile borders; tilted up to 15°."""
    xy = rng.uniform(-1.0, size + 1.0, (n, 2))
    wall = rng.uniform(0.0, 1.2, n // 3)
    xy[: n // 3, 0] = np.where(rng.random(n // 3) < 0.5, wall, size - wall)
    border = tile * rng.integers(0, int(size / tile) + 1, (n // 3, 2))
    xy[n // 3 : 2 * (n // 3)] = border + rng.choice([0.0, 1e-12, -1e-12, 1e-3], (n // 3, 2))
    z = np.asarray(terrain.height(xy[:, 0], xy[:, 1])) + SENSOR_HEIGHT + rng.uniform(0, 0.5, n)
    yaw, tilt, azim = rng.uniform(-math.pi, math.pi, (3, n))
    tilt *= math.radians(15) / math.pi
    rot = np.empty((n, 3, 3))
    for i in range(n):
        c, s = math.cos(yaw[i]), math.sin(yaw[i])
        rz = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])
        axis = np.array([math.cos(azim[i]), math.sin(azim[i]), 0.0])
        k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
        tilt_m = np.eye(3) + math.sin(tilt[i]) * k + (1 - math.cos(tilt[i])) * k @ k
        rot[i] = tilt_m @ rz
    return np.column_stack([xy, z]), rot


def _faulty_health(n: int, rng: np.random.Generator) -> SensorHealth:
    """Range scale, dead sector, noise (×0, ×1, ×6: noisy ranges beyond the tile reach) and a
    dead obstacle sensor, spread over the robots."""
    h = SensorHealth.healthy(n)
    h.obstacle_range_scale[::3] = rng.uniform(0.2, 1.0, len(h.obstacle_range_scale[::3]))
    h.dead_sector[1::4] = (math.radians(-60.0), math.radians(150.0))
    h.noise_scale[2::5] = 6.0
    h.noise_scale[3::7] = 0.0
    h.obstacle_ok[5] = False
    return h


@pytest.mark.parametrize("tile", [TILE_SIZE, 2.5])
@pytest.mark.parametrize("faulty", [False, True])
def test_tiled_obstacle_scan_equals_full_model_scan_for_random_poses(field_sim, tile, faulty):
    """Same hit points, bit for bit, and the same random draws, at 40 × 25 random poses."""
    sim = field_sim
    tiled = _sensors(sim, 11, tile_size=tile)
    plain = _sensors(sim, 11, tile_size=None, segment_tile_size=None)
    rng = np.random.default_rng(5)
    if faulty:
        plain.health = tiled.health = _faulty_health(sim.n, rng)
    size = sim.scenario.world.size
    hits = 0
    for _ in range(25):
        origins, rot = _random_poses(rng, sim.n, size, tile, sim.world.terrain)
        a, b = tiled.obstacle_points(origins, rot), plain.obstacle_points(origins, rot)
        for pa, pb in zip(a, b, strict=True):  # offsets (n + 1,), then the points (P, 3)
            assert pa.shape == pb.shape and np.array_equal(pa, pb)
        hits += len(b[1])
    assert hits > 2000  # the poses really see obstacles and walls
    assert np.array_equal(tiled.noise.drawn, plain.noise.drawn)


@pytest.mark.parametrize("which", ["tiles", "segment_tiles"])
def test_tile_geoms_give_every_geoms_hits_within_reach(field_sim, which):
    """From inside a tile, every ray hit nearer than the tile reach is the one casting against
    every geom finds (same distance), and the tile invents none; farther hits may differ."""
    s = _sensors(field_sim, 0)
    tiles = getattr(s.rays, which)
    rng = np.random.default_rng(8)
    origins, _ = _random_poses(rng, 600, field_sim.scenario.world.size, tiles.size, s.terrain)
    k = 64
    ang = np.linspace(-math.pi, math.pi, k, endpoint=False)
    vec = np.stack(
        [np.broadcast_to(np.cos(ang), (600, k)), np.broadcast_to(np.sin(ang), (600, k)),
         rng.uniform(-0.2, 0.2, (600, k))], axis=2,
    )  # fmt: skip
    cut = np.full(600, 3 * tiles.reach)  # the tile may miss hits beyond its reach
    g = s.rays.geoms
    out = {}
    for name, row in (
        ("tile", tiles.rows_at(origins[:, :2], np.zeros(600, bool))),
        ("full", np.full(600, tiles.full_row)),
    ):
        gid, dist = np.full((600, k), -1, np.intp), np.full((600, k), -1.0)
        ray_kernels.cast_fans(
            g.kind, g.pos, g.mat, g.size, g.rbound, tiles.ptr, tiles.cand, row,
            origins, vec, cut, gid, dist,
        )  # fmt: skip
        out[name] = gid, dist
    (gid, dist), (gid_f, dist_f) = out["tile"], out["full"]
    within_full = (gid_f >= 0) & (dist_f < tiles.reach)
    within_tile = (gid >= 0) & (dist < tiles.reach)
    assert np.array_equal(within_full, within_tile)
    assert np.array_equal(dist[within_tile], dist_f[within_full])
    assert np.array_equal(gid[within_tile], gid_f[within_full])
    assert within_full.sum() > 3000


def test_tiles_list_every_geom_in_reach_of_their_points_and_every_geom_last(field_sim):
    """From any point of a tile, every geom whose footprint is within the reach of that point
    is in the tile's row (ids ascending, fewer than all); the last row holds every geom."""
    s = _sensors(field_sim, 0)
    fp = geom_footprints(s.rays.model, s.rays.data)
    rng = np.random.default_rng(3)
    for tiles in (s.rays.tiles, s.rays.segment_tiles):
        rows = [tiles.cand[tiles.ptr[t] : tiles.ptr[t + 1]] for t in range(len(tiles.ptr) - 1)]
        assert len(rows) == tiles.nx * tiles.ny + 1 and tiles.full_row == len(rows) - 1
        assert np.array_equal(rows[-1], np.arange(s.rays.model.ngeom))
        checked = 0
        for t, row in enumerate(rows[:-1]):
            assert np.all(np.diff(row) > 0) and len(row) < s.rays.model.ngeom
            iy, ix = divmod(t, tiles.nx)
            xy = np.column_stack([tiles.x0 + (ix + rng.random(20)) * tiles.size,
                                  tiles.y0 + (iy + rng.random(20)) * tiles.size])  # fmt: skip
            dx = np.maximum(
                np.maximum(fp[None, :, 0] - xy[:, None, 0], xy[:, None, 0] - fp[None, :, 2]), 0
            )
            dy = np.maximum(
                np.maximum(fp[None, :, 1] - xy[:, None, 1], xy[:, None, 1] - fp[None, :, 3]), 0
            )
            near = np.unique(np.nonzero(np.hypot(dx, dy) <= tiles.reach)[1])
            assert np.isin(near, row).all()
            checked += len(near)
        assert checked > 100


def _random_segments(rng: np.random.Generator, m: int, size: float, terrain):
    """Segments from sensor height: 0–30 m long (some longer than any tile reach), some
    vertical, some starting outside the region, ends up to 3 m above the ground."""
    p0 = rng.uniform(-2.0, size + 2.0, (m, 2))
    length = rng.choice([0.0, 1.0, 4.0, 8.0, 12.0, 30.0], m) * rng.random(m)
    length[::4] = rng.uniform(8.0, 12.0, len(length[::4]))  # near the segment tiles' reach
    ang = rng.uniform(-math.pi, math.pi, m)
    p1 = p0 + length[:, None] * np.column_stack([np.cos(ang), np.sin(ang)])
    z0 = np.asarray(terrain.height(p0[:, 0], p0[:, 1])) + SENSOR_HEIGHT
    z1 = np.asarray(terrain.height(p1[:, 0], p1[:, 1])) + rng.uniform(0.1, 3.0, m)
    return np.column_stack([p0, z0]), np.column_stack([p1, z1])


@pytest.mark.parametrize("tile", [SEGMENT_TILE_SIZE, 6.0])
def test_segment_culling_and_tiles_give_the_full_models_line_of_sight(field_sim, tile):
    """Robot-detector / primary-sensor / communication segments: the same clear/blocked answer
    as one mj_ray each against the whole model, in big batches (culled) and small ones."""
    s = _sensors(field_sim, 0, segment_tile_size=tile)
    plain = _sensors(field_sim, 0, tile_size=None, segment_tile_size=None)
    rng = np.random.default_rng(2)
    p0, p1 = _random_segments(rng, 20000, field_sim.scenario.world.size, s.terrain)
    clear = s.rays.segment_clear(p0, p1)
    assert np.array_equal(clear, plain.rays.segment_clear(p0, p1))
    for lo in range(0, 300, 7):  # batches below the culling threshold
        assert np.array_equal(
            s.rays.segment_clear(p0[lo : lo + 7], p1[lo : lo + 7]), clear[lo : lo + 7]
        )
    assert 0.05 < clear.mean() < 0.95


def test_footprint_grid_never_culls_a_segment_that_an_obstacle_blocks(field_sim):
    """Any segment the full obstacle model blocks (an mj_ray hit within its length) is one the
    footprint grid says may cross a footprint, with fine and coarse grids."""
    s = field_sim.sensors
    rng = np.random.default_rng(4)
    p0, p1 = _random_segments(rng, 4000, field_sim.scenario.world.size, s.terrain)
    fp = geom_footprints(s.rays.model, s.rays.data)
    gid = np.zeros(1, np.int32)
    blocked = np.zeros(len(p0), bool)
    for j, (a, b) in enumerate(zip(p0, p1, strict=True)):
        v = b - a
        length = float(np.linalg.norm(v))
        if length > 1e-9:
            d = mujoco.mj_ray(s.rays.model, s.rays.data, a, v / length, OBSTACLE_MASK, 1, -1, gid)
            blocked[j] = 0 <= d < length
    assert blocked.sum() > 300
    for cell, piece in [(0.25, 4.0), (1.0, 0.5), (0.1, 10.0)]:
        grid = FootprintGrid(fp, s.terrain.region, cell=cell, piece=piece)
        maybe = grid.may_cross(p0[:, :2], p1[:, :2])
        assert not (blocked & ~maybe).any()
        assert maybe.mean() < 0.9  # it does cull


def test_row_norms_equal_numpy_norm_bit_for_bit():
    """The batched segment length equals np.linalg.norm of each row exactly (BLAS dot)."""
    rng = np.random.default_rng(0)
    v = rng.normal(size=(20000, 3)) * rng.uniform(1e-3, 50.0, (20000, 1))
    assert np.array_equal(row_norms(v), np.array([np.linalg.norm(x) for x in v]))


def _same(a, b) -> bool:
    if isinstance(a, np.ndarray):
        return a.shape == b.shape and a.dtype == b.dtype and np.array_equal(a, b)
    if dataclasses.is_dataclass(a):
        return type(a) is type(b) and all(
            _same(getattr(a, f.name), getattr(b, f.name)) for f in dataclasses.fields(a)
        )
    if isinstance(a, tuple):
        return len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b, strict=True))
    return type(a) is type(b) and a == b


def test_run_perceives_the_same_with_and_without_tiles():
    """A 3 s run with obstacle-sensor and noise faults on hills: every Perception field of every
    robot and tick equals the plain sensors' (same seeds), and the random draws match."""
    faults = (
        "faults=[{robot=0, kind='obstacle_avoidance', magnitude=0.4, sector=[-90.0, 180.0],"
        " start=0.5}, {robot=1, kind='sensor_noise', magnitude=6.0, start=0.3},"
        " {robot=2, kind='sensor_noise', magnitude=0.0, start=1.0, stop=2.0}]"
    )
    scenario = default_scenario(
        [o.replace("count=40", "count=30") for o in FIELD] + ["run.duration=3", faults]
    )
    sim = Simulation(scenario)
    plain = Sensors(
        sim.world,
        sim.model,
        sim.data,
        scenario.sensors,
        copy.deepcopy(sim.sensors.noise.rngs),
        tile_size=None,
        segment_tile_size=None,
    )
    plain.health = sim.sensors.health  # faults change both
    seen = {"obstacle_points": 0, "robots": 0, "targets": 0, "steep_points": 0}

    def detect(state):
        sources = sim.task_sources()
        want = plain.sense(sim.time, state, sources)
        got = sim.sensors.sense(sim.time, state, sources)
        for pw, pg in zip(want, got, strict=True):
            assert _same(pw, pg)
            for key in seen:
                seen[key] += len(getattr(pg, key))
        return got

    sim.detect = detect
    assert sim.run().status == "ok"
    assert all(count > 0 for count in seen.values()), seen
    assert np.array_equal(sim.sensors.noise.drawn, plain.noise.drawn)


def test_ray_tiles_cover_the_region_and_reject_a_bad_tile_size(field_sim):
    s = field_sim.sensors
    fp, geoms = geom_footprints(s.rays.model, s.rays.data), np.arange(s.rays.model.ngeom)
    with pytest.raises(ValueError, match="tile_size"):
        RayTiles(fp, geoms, s.terrain.region, 6.0, 0.0)
    idx = s.rays.tiles.index(np.array([[0.0, 0.0], [99.999, 99.999], [-0.1, 5.0], [50.0, 100.5]]))
    assert (
        idx[0] == 0 and idx[1] == s.rays.tiles.nx * s.rays.tiles.ny - 1 and idx[2] == idx[3] == -1
    )
    untiled = RayTiles(fp, geoms, s.terrain.region, 6.0, None)
    rows = untiled.rows_at(np.array([[1.0, 1.0], [50.0, 50.0]]), np.zeros(2, bool))
    assert untiled.full_row == 0 and np.array_equal(rows, [0, 0])
