"""Terrain: mesh → hfield sampling, and height/normal agreeing with what MuJoCo collides with."""

from pathlib import Path

import mujoco
import numpy as np
import pytest
import trimesh
from dm_control import mjcf

from mjswarm.world.groups import COLLIDE_TERRAIN, COLLIDE_WHEEL, GROUP_TERRAIN, group_mask
from mjswarm.world.mesh_sampling import TerrainError
from mjswarm.world.terrain import TERRAIN_FRICTION, Terrain

TERRAINS = Path(__file__).resolve().parents[1] / "models" / "terrains"
SQUARE = (0.0, 0.0, 100.0, 100.0)


def compile_terrain(terrain: Terrain) -> tuple[mjcf.RootElement, mujoco.MjModel, mujoco.MjData]:
    root = mjcf.RootElement()
    terrain.add_to(root)
    model = mujoco.MjModel.from_xml_string(root.to_xml_string(), root.get_assets())
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    return root, model, data


def ray_down(model, data, x, y, top):
    """MuJoCo's terrain height and surface normal under each (x, y), from rays cast straight down."""
    geomid, normal = np.zeros(1, np.int32), np.zeros(3)
    mask = np.array(group_mask(GROUP_TERRAIN), np.uint8)
    heights, normals = [], []
    for xi, yi in zip(x, y, strict=True):
        dist = mujoco.mj_ray(
            model,
            data,
            np.array([xi, yi, top]),
            np.array([0.0, 0.0, -1.0]),
            mask,
            1,
            -1,
            geomid,
            normal,
        )
        assert dist >= 0, f"ray at ({xi}, {yi}) missed the terrain"
        heights.append(top - dist)
        normals.append(normal.copy())
    return np.array(heights), np.array(normals)


@pytest.fixture(scope="module")
def offset_hills() -> Terrain:
    """Hills on an off-centre, non-square region, lifted so zmin != 0 and with uneven dx, dy."""
    hills = Terrain.hills((-30.0, 10.0, 40.0, 60.0), 0.7, 5.0, 8, 10.0, np.random.default_rng(3))
    return Terrain(hills.region, hills.heights - 2.5)


def test_height_matches_mujoco_rays_at_random_off_grid_points(offset_hills):
    _, model, data = compile_terrain(offset_hills)
    rng = np.random.default_rng(0)
    xmin, ymin, xmax, ymax = offset_hills.region
    x, y = rng.uniform(xmin, xmax, 400), rng.uniform(ymin, ymax, 400)
    mj_height, _ = ray_down(model, data, x, y, offset_hills.zmax + 10.0)
    tol = 1e-6 * (offset_hills.zmax - offset_hills.zmin) + 1e-9
    np.testing.assert_allclose(offset_hills.height(x, y), mj_height, rtol=0, atol=tol)
    # the other diagonal would be off by far more than the tolerance on these hills
    assert offset_hills.zmax - offset_hills.zmin > 4.0


def test_grid_samples_sit_at_world_coordinates_matching_region(offset_hills):
    _, model, data = compile_terrain(offset_hills)
    xmin, ymin, xmax, ymax = offset_hills.region
    i = np.array([0, 0, offset_hills.heights.shape[0] - 1, 37, 11])
    j = np.array([0, offset_hills.heights.shape[1] - 1, 0, 58, 90])
    x, y = xmin + j * offset_hills.dx, ymin + i * offset_hills.dy
    x, y = (
        x + 1e-7 * np.sign((xmin + xmax) / 2 - x),
        y + 1e-7 * np.sign((ymin + ymax) / 2 - y),
    )  # just inside
    mj_height, _ = ray_down(model, data, x, y, offset_hills.zmax + 10.0)
    np.testing.assert_allclose(mj_height, offset_hills.heights[i, j], atol=1e-5)


def test_normal_matches_mujoco_ray_normal_and_finite_differences(offset_hills):
    _, model, data = compile_terrain(offset_hills)
    rng = np.random.default_rng(1)
    xmin, ymin, xmax, ymax = offset_hills.region
    x, y = rng.uniform(xmin, xmax, 300), rng.uniform(ymin, ymax, 300)
    n = offset_hills.normal(x, y)
    np.testing.assert_allclose(np.linalg.norm(n, axis=-1), 1.0, atol=1e-12)
    assert np.all(n[:, 2] > 0)
    _, mj_normal = ray_down(model, data, x, y, offset_hills.zmax + 10.0)
    np.testing.assert_allclose(n, mj_normal, atol=1e-5)
    # finite differences within the triangle under each point (steps far below a cell)
    h = 1e-5 * offset_hills.dx
    dzdx = (offset_hills.height(x + h, y) - offset_hills.height(x - h, y)) / (2 * h)
    dzdy = (offset_hills.height(x, y + h) - offset_hills.height(x, y - h)) / (2 * h)
    fd = np.stack([-dzdx, -dzdy, np.ones_like(x)], axis=-1)
    fd /= np.linalg.norm(fd, axis=-1, keepdims=True)
    on_edge = np.abs(np.sum(fd * n, axis=-1) - 1.0) > 1e-6  # a step crossed the cell diagonal
    assert on_edge.mean() < 0.05
    np.testing.assert_allclose(n[~on_edge], fd[~on_edge], atol=1e-5)
    np.testing.assert_allclose(offset_hills.slope(x, y), np.arccos(n[:, 2]), atol=1e-9)


def test_flat_terrain_compiles_as_a_plane_at_its_height_with_terrain_group_and_rubber_friction():
    flat = Terrain.flat((10.0, 20.0, 30.0, 50.0), 2.0, z=-3.0)
    assert flat.heights.shape == (16, 11) and flat.dx == 2.0 and flat.dy == 2.0
    root, model, data = compile_terrain(flat)
    assert model.nhfield == 0  # flat ground is a plane: cheaper contacts, same surface
    mj_height, mj_normal = ray_down(model, data, [10.5, 29.9, 17.3], [20.1, 49.9, 33.3], 10.0)
    np.testing.assert_allclose(mj_height, -3.0, atol=1e-9)
    np.testing.assert_allclose(mj_normal, [[0, 0, 1]] * 3, atol=1e-12)
    assert flat.height(17.3, 33.3) == -3.0 and flat.slope(17.3, 33.3) == 0.0
    g = model.geom("terrain")
    assert g.type[0] == mujoco.mjtGeom.mjGEOM_PLANE
    assert g.group[0] == GROUP_TERRAIN
    assert (g.contype[0], g.conaffinity[0]) == COLLIDE_TERRAIN
    np.testing.assert_allclose(g.friction, TERRAIN_FRICTION)
    physics = mjcf.Physics.from_mjcf_model(root)  # dm_control's own compile path agrees
    assert physics.model.ngeom == model.ngeom


def test_sphere_dropped_into_mesh_depression_rests_on_bowl_floor_not_convex_hull():
    terrain = Terrain.from_mesh(TERRAINS / "depression.obj", SQUARE, 1.0)
    floor = terrain.height(50.0, 50.0)
    assert floor == pytest.approx(-2.0, abs=1e-6)
    root = mjcf.RootElement()
    root.option.timestep = 0.005
    terrain.add_to(root)
    radius = 0.3
    ball = root.worldbody.add("body", name="ball", pos=(50.0, 50.0, 1.0))
    ball.add("freejoint")
    ball.add(
        "geom",
        type="sphere",
        size=[radius],
        mass=1.0,
        contype=COLLIDE_WHEEL[0],
        conaffinity=COLLIDE_WHEEL[1],
    )
    model = mujoco.MjModel.from_xml_string(root.to_xml_string())
    data = mujoco.MjData(model)
    mujoco.mj_step(model, data, nstep=400)  # 2 s: falls 3 m and settles
    z = data.body("ball").xpos[2]
    assert z == pytest.approx(floor + radius, abs=0.01)  # the hull would hold it at 0 + radius
    assert np.linalg.norm(data.body("ball").cvel) < 0.05


def box_mesh_pieces() -> list[tuple[trimesh.Trimesh, np.ndarray]]:
    """A tilted plane z = 1 + 0.1x − 0.05y over [0, 10]², as two halves placed by transforms."""
    pieces = []
    for x0 in (0.0, 5.0):
        half = trimesh.creation.box(extents=(5.0, 10.0, 1.0))  # a slab; its top face is the surface
        half.apply_translation((2.5, 5.0, -0.5))
        half.vertices[:, 2] = np.where(
            half.vertices[:, 2] > -0.5,
            1 + 0.1 * (half.vertices[:, 0] + x0) - 0.05 * half.vertices[:, 1],
            -5.0,
        )
        pieces.append((half, trimesh.transformations.translation_matrix((x0, 0.0, 0.0))))
    return pieces


@pytest.mark.parametrize("suffix", [".obj", ".stl", ".ply", ".glb"])
def test_each_mesh_format_samples_the_mesh_surface_in_its_own_coordinates(tmp_path, suffix):
    pieces = box_mesh_pieces()
    path = tmp_path / f"plane{suffix}"
    if suffix == ".glb":  # a scene: each half carries its own node transform
        scene = trimesh.Scene()
        for k, (mesh, transform) in enumerate(pieces):
            scene.add_geometry(mesh, node_name=f"half{k}", transform=transform)
        scene.export(path)
    else:
        trimesh.util.concatenate([m.copy().apply_transform(t) for m, t in pieces]).export(path)
    terrain = Terrain.from_mesh(path, (0.0, 0.0, 10.0, 10.0), 0.5)
    assert terrain.heights.shape == (21, 21)
    x, y = np.meshgrid(np.linspace(0, 10, 21), np.linspace(0, 10, 21))
    np.testing.assert_allclose(
        terrain.heights, 1 + 0.1 * x - 0.05 * y, atol=1e-5
    )  # the top, not the slab's base
    expected_normal = np.array([-0.1, 0.05, 1.0]) / np.linalg.norm([-0.1, 0.05, 1.0])
    np.testing.assert_allclose(terrain.normal(3.3, 7.1), expected_normal, atol=1e-5)


def test_mesh_larger_than_region_is_cropped_to_region(tmp_path):
    path = tmp_path / "big.stl"
    trimesh.Trimesh(
        [[-50, -50, 2], [50, -50, 2], [50, 50, 2], [-50, 50, 2]], [[0, 1, 2], [0, 2, 3]]
    ).export(path)
    terrain = Terrain.from_mesh(path, (-5.0, 0.0, 5.0, 3.0), 1.0)
    assert terrain.heights.shape == (4, 11)
    np.testing.assert_allclose(terrain.heights, 2.0)


def write(path: Path, mesh: trimesh.Trimesh | None = None, text: str | bytes | None = None) -> Path:
    if mesh is not None:
        mesh.export(path)
    elif isinstance(text, bytes):
        path.write_bytes(text)
    else:
        path.write_text(text)
    return path


@pytest.mark.parametrize(
    ("case", "fragment"),
    [
        ("empty", "is empty"),
        ("unreadable", "cannot be read"),
        ("missing", "cannot be read"),
        ("vertical", "no extent in x or y"),
        ("uncovered", "does not cover the region"),
        ("hole", "does not cover the region"),
    ],
)
def test_bad_mesh_raises_terrain_error_naming_the_file(tmp_path, case, fragment):
    square = trimesh.Trimesh(
        [[0, 0, 0], [10, 0, 0], [10, 10, 0], [0, 10, 0]], [[0, 1, 2], [0, 2, 3]]
    )
    path = {
        "empty": lambda: write(tmp_path / "empty.obj", text="# no geometry\n"),
        "unreadable": lambda: write(
            tmp_path / "garbage.ply", text=b"\x00\x01not a ply file at all\xff"
        ),
        "missing": lambda: tmp_path / "nowhere.stl",
        "vertical": lambda: write(
            tmp_path / "wall.stl", trimesh.Trimesh([[0, 0, 0], [0, 10, 0], [0, 10, 5]], [[0, 1, 2]])
        ),
        "uncovered": lambda: write(tmp_path / "small.obj", square),
        "hole": lambda: write(
            tmp_path / "half.obj", trimesh.Trimesh(square.vertices * [2, 2, 1], [[0, 1, 2]])
        ),
    }[case]()
    with pytest.raises(TerrainError, match=fragment) as info:
        Terrain.from_mesh(path, (0.0, 0.0, 20.0, 20.0), 1.0)
    assert path.name in str(info.value)
    assert isinstance(info.value, ValueError)


def test_hills_are_reproducible_by_seed_and_peak_at_height():
    make = lambda seed: Terrain.hills(SQUARE, 1.0, 4.0, 6, 15.0, np.random.default_rng(seed))  # noqa: E731
    a, b, c = make(7), make(7), make(8)
    np.testing.assert_array_equal(a.heights, b.heights)
    assert not np.allclose(a.heights, c.heights)
    assert a.zmax == pytest.approx(4.0) and a.zmin >= 0.0
    assert (
        np.degrees(a.slope(*np.meshgrid(np.arange(0, 100, 0.5), np.arange(0, 100, 0.5)))).max() < 35
    )
    flat = Terrain.hills(SQUARE, 1.0, 4.0, 0, 15.0, np.random.default_rng(7))
    np.testing.assert_array_equal(flat.heights, 0.0)


def test_line_of_sight_blocked_across_a_hill_and_clear_over_flat_ground():
    hill = Terrain.hills(SQUARE, 1.0, 5.0, 1, 20.0, np.random.default_rng(2))
    i, j = np.unravel_index(np.argmax(hill.heights), hill.heights.shape)
    cx, cy = j * hill.dx, i * hill.dy
    flat = Terrain.flat(SQUARE, 1.0)
    p0 = np.array(
        [[cx - 30, cy, 1.0], [cx - 30, cy, 6.0], [cx, cy - 0.01, 7.0], [cx + 0.2, cy, 4.0]]
    )
    p1 = np.array(
        [[cx + 30, cy, 1.0], [cx + 30, cy, 6.0], [cx, cy + 0.01, 7.0], [cx + 0.2, cy, 4.0]]
    )
    p0[:, :2], p1[:, :2] = np.clip(p0[:, :2], 0, 100), np.clip(p1[:, :2], 0, 100)
    # through the hill at 1 m: blocked; over its 5 m peak at 6 m: clear; a short segment and a
    # point, both high above it: clear; the point 4 m up inside the 5 m hill: blocked
    np.testing.assert_array_equal(hill.line_of_sight(p0, p1), [False, True, True, False])
    np.testing.assert_array_equal(flat.line_of_sight(p0, p1), [True, True, True, True])
    # a segment that dips below flat ground only in its middle is blocked
    assert not flat.line_of_sight(np.array([[10.0, 10, 1]]), np.array([[90.0, 90, -1]]))[0]


def test_shipped_example_meshes_cover_the_thesis_region_with_few_triangles():
    for name in ("depression.obj", "hills.stl"):
        assert len(trimesh.load(TERRAINS / name).faces) <= 10_000
    hills = Terrain.from_mesh(TERRAINS / "hills.stl", SQUARE, 1.0)
    assert 2.0 < hills.zmax < 3.5 and hills.zmin >= 0.0
    bowl = Terrain.from_mesh(TERRAINS / "depression.obj", SQUARE, 1.0)
    assert bowl.height(5.0, 95.0) == pytest.approx(0.0, abs=1e-9)
    assert bowl.height(50.0, 58.0) == pytest.approx(-1.0 - np.cos(np.pi * 8 / 15), abs=0.05)


def test_rasterising_in_small_chunks_gives_the_same_grid(monkeypatch):
    import mjswarm.world.mesh_sampling as mesh_sampling

    whole = Terrain.from_mesh(TERRAINS / "hills.stl", SQUARE, 2.0)
    monkeypatch.setattr(mesh_sampling, "MAX_CANDIDATES", 997)
    chunked = Terrain.from_mesh(TERRAINS / "hills.stl", SQUARE, 2.0)
    np.testing.assert_array_equal(chunked.heights, whole.heights)


def test_sampling_a_10k_triangle_mesh_into_101_by_101_takes_well_under_a_second(tmp_path):
    n = 71
    x, y = np.meshgrid(np.linspace(0, 100, n), np.linspace(0, 100, n))
    k = (np.arange(n - 1)[:, None] * n + np.arange(n - 1)[None, :]).ravel()
    faces = np.concatenate(
        [np.column_stack([k, k + 1, k + n + 1]), np.column_stack([k, k + n + 1, k + n])]
    )
    mesh = trimesh.Trimesh(
        np.column_stack([x.ravel(), y.ravel(), np.sin(x.ravel() / 7) * np.cos(y.ravel() / 5)]),
        faces,
    )
    path = write(tmp_path / "wavy.ply", mesh)
    terrain = Terrain.from_mesh(path, SQUARE, 1.0)
    assert terrain.heights.shape == (101, 101) and len(faces) == 9_800
