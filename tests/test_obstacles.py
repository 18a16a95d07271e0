"""Obstacles: thesis test shapes (§6.1.1), random fields (§6.5.1.2), walls, MJCF geoms."""

import math

import mujoco
import numpy as np
import pytest
from dm_control import mjcf
from scipy.spatial import Delaunay

from mjswarm.scenario import ObstacleSpec
from mjswarm.world.groups import COLLIDE_OBSTACLE, GROUP_OBSTACLE, group_mask
from mjswarm.world.obstacle_field import generate_obstacles
from mjswarm.world.obstacles import (
    SINK,
    Primitive,
    add_to,
    boundary_walls,
    covered_fraction,
    occupied,
    shape_primitives,
    wall_thickness,
)

SHAPES = ["box", "cylinder", "rectangular", "partially_concave", "concave", "strongly_concave"]
CONCAVE = ["partially_concave", "concave", "strongly_concave"]


def flat(x, y):
    return np.zeros_like(x)


def compile_world(prims, ground=flat):
    root = mjcf.RootElement()
    geoms = add_to(root, prims, ground)
    return mujoco.MjModel.from_xml_string(root.to_xml_string()), geoms


def ray_distances(model, origin, angles, z):
    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)
    mask = np.array(group_mask(GROUP_OBSTACLE), dtype=np.uint8)
    geomid = np.zeros(1, dtype=np.int32)
    out = []
    for a in angles:
        vec = np.array([math.cos(a), math.sin(a), 0.0])
        pnt = np.array([origin[0], origin[1], z])
        out.append(mujoco.mj_ray(model, data, pnt, vec, mask, 1, -1, geomid))
    return np.array(out)


def corners(p: Primitive) -> np.ndarray:
    if p.kind == "cylinder":
        ang = np.linspace(0, 2 * np.pi, 64, endpoint=False)
        return np.asarray(p.center) + p.half_size[0] * np.column_stack([np.cos(ang), np.sin(ang)])
    c, s = math.cos(p.yaw), math.sin(p.yaw)
    hx, hy = p.half_size
    local = np.array([[hx, hy], [-hx, hy], [-hx, -hy], [hx, -hy]])
    return np.asarray(p.center) + local @ np.array([[c, s], [-s, c]])


def to_world(spec: ObstacleSpec, local: np.ndarray) -> np.ndarray:
    yaw = math.radians(spec.yaw)
    c, s = math.cos(yaw), math.sin(yaw)
    return np.asarray(spec.position) + np.asarray(local) @ np.array([[c, s], [-s, c]])


@pytest.mark.parametrize("shape", SHAPES)
def test_each_thesis_shape_compiles_as_static_obstacle_geoms(shape):
    spec = ObstacleSpec(shape=shape, position=(3.0, -2.0), size=(6.0, 4.0), height=1.2, yaw=25.0)
    prims = shape_primitives(spec)
    model, _ = compile_world(prims)
    assert (
        model.ngeom
        == len(prims)
        == {"partially_concave": 2, "concave": 3}.get(
            shape, 5 if shape == "strongly_concave" else 1
        )
    )
    assert (model.geom_group == GROUP_OBSTACLE).all()
    assert (model.geom_contype == COLLIDE_OBSTACLE[0]).all()
    assert (model.geom_conaffinity == COLLIDE_OBSTACLE[1]).all()
    bodies = model.geom_bodyid
    assert (model.body_parentid[bodies] == 0).all() and (
        model.body_jntnum[bodies] == 0
    ).all()  # static
    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)
    half_z = model.geom_size[:, 1 if shape == "cylinder" else 2]
    np.testing.assert_allclose(data.geom_xpos[:, 2] + half_z, 1.2)  # 1.2 m above flat ground
    np.testing.assert_allclose(data.geom_xpos[:, 2] - half_z, -SINK)


@pytest.mark.parametrize("shape", CONCAVE)
@pytest.mark.parametrize("yaw", [0.0, 70.0])
def test_concave_shapes_leave_an_empty_cup_inside_their_convex_hull(shape, yaw):
    spec = ObstacleSpec(shape=shape, position=(10.0, 5.0), size=(10.0, 8.0), height=1.0, yaw=yaw)
    prims = shape_primitives(spec)
    cup = to_world(spec, [[0.0, 0.0]])
    hull = Delaunay(np.vstack([corners(p) for p in prims]))
    assert hull.find_simplex(cup)[0] >= 0
    assert not occupied(prims, cup)[0]
    # The cup's opening faces -x (shape frame): the back (+x) is walled, the front is not.
    back, front = to_world(spec, [[4.8, 0.0]]), to_world(spec, [[-4.8, 0.0]])
    assert occupied(prims, back)[0]
    assert not occupied(prims, front)[0]


def escape_fraction(spec: ObstacleSpec) -> float:
    """Share of straight lines from the cup centre that leave the shape without hitting it."""
    prims = shape_primitives(spec)
    ang = np.linspace(0, 2 * np.pi, 360, endpoint=False)
    steps = np.linspace(0.0, 20.0, 400)
    local = steps[None, :, None] * np.stack([np.cos(ang), np.sin(ang)], axis=1)[:, None, :]
    hit = occupied(prims, to_world(spec, local.reshape(-1, 2))).reshape(len(ang), len(steps))
    return float((~hit.any(axis=1)).mean())


def test_shapes_get_harder_to_escape_from_partially_concave_to_strongly_concave():
    kw = dict(position=(0.0, 0.0), size=(10.0, 10.0), height=1.0, yaw=15.0)
    frac = [escape_fraction(ObstacleSpec(shape=s, **kw)) for s in CONCAVE]
    assert frac[0] > frac[1] > frac[2] > 0.0
    # Analytic escape cones from the centre of a 10 x 10 m shape with 1 m walls:
    # L: between the corners (4, 5) and (-5, -4); U: the mouth edge (-5, +-4); C: (-5, +-5/3).
    l_cone = (2 * np.pi + math.atan2(-4, -5) - math.atan2(5, 4)) / (2 * np.pi)
    assert frac[0] == pytest.approx(l_cone, abs=0.01)
    assert frac[1] == pytest.approx(2 * math.atan(4 / 5) / (2 * np.pi), abs=0.01)
    assert frac[2] == pytest.approx(2 * math.atan(5 / 3 / 5) / (2 * np.pi), abs=0.01)


@pytest.mark.parametrize("yaw", [0.0, 37.0])
def test_shape_union_area_matches_covered_fraction(yaw):
    length, width = 10.0, 8.0
    t = wall_thickness(length, width)
    expected = {
        "rectangular": length * width,
        "partially_concave": length * width - (length - t) * (width - t),
        "concave": length * width - (length - t) * (width - 2 * t),
        "strongly_concave": length * width
        - (length - t) * (width - 2 * t)
        + 2 * t * (width / 3 - t),
        "cylinder": math.pi * (length / 2) ** 2,
    }
    region = (0.0, 0.0, 30.0, 30.0)
    for shape, area in expected.items():
        spec = ObstacleSpec(shape=shape, position=(15.0, 15.0), size=(length, width), yaw=yaw)
        prims = shape_primitives(spec)
        assert sum(p.area for p in prims) == pytest.approx(area)
        measured = covered_fraction(prims, region, cell=0.05) * 900.0
        assert measured == pytest.approx(area, rel=0.01), shape


def test_mujoco_geoms_sit_where_occupied_says_the_shape_is():
    spec = ObstacleSpec(
        shape="strongly_concave", position=(4.0, 3.0), size=(9.0, 7.0), height=2.0, yaw=33.0
    )
    prims = shape_primitives(spec)
    model, _ = compile_world(prims)
    origin = to_world(spec, [[0.0, 0.0]])[0]
    ang = np.linspace(0, 2 * np.pi, 72, endpoint=False)
    dist = ray_distances(model, origin, ang, z=1.0)
    steps = np.arange(0.0, 15.0, 0.01)
    for a, d in zip(ang, dist, strict=True):
        pts = origin + steps[:, None] * np.array([math.cos(a), math.sin(a)])
        hit = occupied(prims, pts)
        if hit.any():
            assert d == pytest.approx(steps[hit.argmax()], abs=0.02)
        else:
            assert d == -1


SEEDS = [0, 1, 2, 7, 123]


@pytest.mark.parametrize("seed", SEEDS)
def test_generator_hits_thesis_density_on_100m_region(seed):
    prims = generate_obstacles(100.0, 0.105, np.random.default_rng(seed), 1.0, 5.0, 1.5)
    assert covered_fraction(prims, 100.0) == pytest.approx(0.105, abs=0.005)
    kinds = {p.kind for p in prims}
    assert kinds == {"box", "cylinder"}
    sides = np.array([2 * np.asarray(p.half_size) for p in prims])
    assert sides.min() >= 1.0 - 1e-9 and sides.max() <= 5.0 + 1e-9
    assert all(p.height == 1.5 for p in prims)


def test_generator_is_reproducible_by_seed():
    a = generate_obstacles(100.0, 0.105, np.random.default_rng(42), 1.0, 5.0, 1.5)
    b = generate_obstacles(100.0, 0.105, np.random.default_rng(42), 1.0, 5.0, 1.5)
    c = generate_obstacles(100.0, 0.105, np.random.default_rng(43), 1.0, 5.0, 1.5)
    assert a == b
    assert a != c


def test_generated_obstacles_respect_keepouts_gaps_and_region():
    keepout = [(50.0, 50.0, 8.0), (10.0, 90.0, 5.0)]
    region = (0.0, 0.0, 60.0, 100.0)
    prims = generate_obstacles(region, 0.15, np.random.default_rng(3), 1.0, 5.0, 1.0, keepout)
    assert covered_fraction(prims, region) == pytest.approx(0.15, abs=0.005)
    # keepouts: no obstacle point inside any disc
    for x, y, r in keepout:
        rr, aa = np.meshgrid(np.linspace(0, r - 1e-6, 40), np.linspace(0, 2 * np.pi, 90))
        disc = np.column_stack([x + (rr * np.cos(aa)).ravel(), y + (rr * np.sin(aa)).ravel()])
        assert not occupied(prims, disc).any()
    # fully inside the region
    pts = np.vstack([corners(p) for p in prims])
    assert (
        (pts >= -1e-9).all() and (pts[:, 0] <= 60 + 1e-9).all() and (pts[:, 1] <= 100 + 1e-9).all()
    )
    # gaps >= 1.5 m: obstacles grown by 0.749 m never overlap each other
    assert max_cover_count(prims, region, margin=0.749) == 1


def max_cover_count(prims, region, margin, cell=0.1):
    """Most primitives (grown by margin) covering one raster cell centre."""
    x0, y0, x1, y1 = region
    xs, ys = np.arange(x0, x1, cell) + cell / 2, np.arange(y0, y1, cell) + cell / 2
    count = np.zeros((len(ys), len(xs)), dtype=int)
    for p in prims:
        ex, ey = p.extent
        i = slice(*np.searchsorted(xs, [p.center[0] - ex - margin, p.center[0] + ex + margin]))
        j = slice(*np.searchsorted(ys, [p.center[1] - ey - margin, p.center[1] + ey + margin]))
        gx, gy = np.meshgrid(xs[i], ys[j])
        pts = np.column_stack([gx.ravel(), gy.ravel()])
        count[j, i] += occupied([p], pts, margin).reshape(gx.shape)
    return count.max()


def test_generator_raises_when_the_density_cannot_be_placed():
    with pytest.raises(ValueError, match="density"):
        generate_obstacles(10.0, 0.5, np.random.default_rng(0), 1.0, 5.0, 1.0, max_attempts=2000)


def test_zero_density_gives_no_obstacles():
    assert generate_obstacles(100.0, 0.0, np.random.default_rng(0), 1.0, 5.0, 1.0) == []


def test_boundary_walls_enclose_the_region_in_every_direction():
    size = 40.0
    walls = boundary_walls(size, height=1.5)
    model, _ = compile_world(walls)
    ang = np.linspace(0, 2 * np.pi, 360, endpoint=False)
    centre = (size / 2, size / 2)
    dist = ray_distances(model, centre, ang, z=0.75)
    assert (dist > 0).all()
    # the hit lies on the region's boundary (walls are just outside it)
    c, s = np.abs(np.cos(ang)), np.abs(np.sin(ang))
    to_edge = (size / 2) / np.maximum(c, s)
    np.testing.assert_allclose(dist, to_edge, atol=1e-6)
    # the corners are closed too (the left/right walls span them)
    t = 0.5
    corner_centres = np.array(
        [
            [-t / 2, -t / 2],
            [size + t / 2, -t / 2],
            [-t / 2, size + t / 2],
            [size + t / 2, size + t / 2],
        ]
    )
    assert occupied(walls, corner_centres).all()
    assert covered_fraction(walls, size) == 0.0


def test_occupied_grows_primitives_by_margin():
    box = Primitive("box", (0.0, 0.0), (2.0, 1.0), 1.0, yaw=math.pi / 2)  # long side along y
    cyl = Primitive("cylinder", (10.0, 0.0), (1.5, 1.5), 1.0)
    pts = np.array([[0.0, 1.9], [1.4, 0.0], [0.0, 2.4], [10.0, 1.4], [10.0, 1.9], [1.4, 2.4]])
    assert occupied([box, cyl], pts).tolist() == [True, False, False, True, False, False]
    # grown by 0.5 m with rounded corners: (1.4, 2.4) is 0.57 m from the corner (1, 2)
    assert occupied([box, cyl], pts, margin=0.5).tolist() == [True, True, True, True, True, False]
    assert occupied([], pts).tolist() == [False] * 6


def sloped(x, y):
    return 0.3 * x - 0.2 * y + 1.0


def bumpy(x, y):
    return 0.8 * np.sin(0.9 * x) * np.cos(0.7 * y) + 0.1 * x


@pytest.mark.parametrize("ground", [sloped, bumpy])
def test_add_to_on_uneven_ground_sinks_every_geom_below_the_terrain(ground):
    prims = [
        *shape_primitives(
            ObstacleSpec(
                shape="concave", position=(5.0, 5.0), size=(6.0, 4.0), height=1.0, yaw=20.0
            )
        ),
        Primitive("cylinder", (12.0, 3.0), (1.2, 1.2), 2.0),
        *boundary_walls((0.0, 0.0, 15.0, 10.0), height=1.5),
    ]
    model, _ = compile_world(prims, ground)
    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)
    for p, pos, size in zip(prims, data.geom_xpos, model.geom_size, strict=True):
        half_z = size[1] if p.kind == "cylinder" else size[2]
        bottom, top = pos[2] - half_z, pos[2] + half_z
        # dense samples under the footprint
        ex, ey = p.extent
        g = np.mgrid[-ex:ex:60j, -ey:ey:60j].reshape(2, -1).T + np.asarray(p.center)
        g = g[occupied([p], g)]
        z = ground(g[:, 0], g[:, 1])
        assert (bottom < z).all()
        # sunk SINK m below the lowest point, height above the highest (terrain sampled 0.25 m apart)
        assert bottom <= z.min() - SINK + 0.02
        assert top >= z.max() + p.height - 0.02
        if ground is sloped:  # a plane: extremes at the footprint's corners, exactly
            assert bottom == pytest.approx(z.min() - SINK, abs=0.05)
            assert top == pytest.approx(z.max() + p.height, abs=0.05)
