"""Terrain meshes in their own coordinates placed in the region by the world.terrain keys."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from mjswarm import progress
from mjswarm.paths import MODELS, SCENARIOS
from mjswarm.scenario import ScenarioError, default_scenario, load_scenario
from mjswarm.seeding import SeedStreams
from mjswarm.world.arena import make_terrain
from mjswarm.world.mesh_placement import MeshPlacement
from mjswarm.world.mesh_sampling import TerrainError
from mjswarm.world.terrain import Terrain


def _grid(path, x0, x1, y0, y1, height, n=41):
    """A triangulated height grid over [x0, x1] × [y0, y1] with z = height(x, y), saved."""
    x, y = np.meshgrid(np.linspace(x0, x1, n), np.linspace(y0, y1, n))
    v = np.column_stack([x.ravel(), y.ravel(), height(x, y).ravel()])
    k = np.arange(n - 1)
    c = (k[:, None] * n + k[None, :]).ravel()
    f = np.concatenate(
        [np.column_stack([c, c + 1, c + n + 1]), np.column_stack([c, c + n + 1, c + n])]
    )
    trimesh.Trimesh(v, f, process=False).export(path)
    return path


def _plane(x, y):
    return 0.02 * x + 0.01 * y


REGION = (0.0, 0.0, 100.0, 100.0)


def test_origin_centred_mesh_runs_with_fit_region(tmp_path):
    mesh = _grid(tmp_path / "c.obj", -1, 1, -1, 1, lambda x, y: 0.1 * x + 0.05 * y)
    with pytest.raises(TerrainError, match=r"spans x -1\.\.1, y -1\.\.1"):
        Terrain.from_mesh(mesh, REGION, 1.0)  # in its own coordinates it misses the region
    t = Terrain.from_mesh(mesh, REGION, 1.0, MeshPlacement(fit="region"))
    # one factor (50) on x, y and z: slopes are kept; the mesh centre is the region centre
    assert t.height(50.0, 50.0) == pytest.approx(0.0, abs=1e-9)
    assert t.height(75.0, 50.0) == pytest.approx(0.1 * 25.0, abs=1e-6)
    assert t.height(50.0, 100.0) == pytest.approx(0.05 * 50.0, abs=1e-6)
    assert t.mesh_error[0] < 1e-9  # a plane is an hfield exactly
    z = Terrain.from_mesh(mesh, REGION, 1.0, MeshPlacement(fit="region", z_scale=2.5))
    assert z.height(75.0, 50.0) == pytest.approx(2.5 * 0.1 * 25.0, abs=1e-6)


def test_offset_mesh_in_its_own_utm_like_coordinates(tmp_path):
    mesh = _grid(tmp_path / "utm.stl", 500, 600, 1200, 1300, lambda x, y: 40 + 0.02 * (x - 500))
    placed = MeshPlacement(offset=(-500.0, -1200.0, -40.0))
    t = Terrain.from_mesh(mesh, REGION, 1.0, placed)
    assert t.height(0.0, 0.0) == pytest.approx(0.0, abs=1e-9)
    assert t.height(50.0, 20.0) == pytest.approx(1.0, abs=1e-9)
    cropped = MeshPlacement(crop=(550.0, 1250.0, 600.0, 1300.0), fit="region")
    c = Terrain.from_mesh(mesh, REGION, 1.0, cropped)  # a quarter, blown up ×2
    assert c.height(0.0, 0.0) == pytest.approx(2 * (40 + 0.02 * 50), abs=1e-6)
    assert c.height(100.0, 0.0) == pytest.approx(2 * (40 + 0.02 * 100), abs=1e-6)


def test_coverage_tolerates_one_cell_and_names_the_placed_bounds_beyond(tmp_path):
    short = _grid(tmp_path / "short.obj", 0, 99.935, 0, 99.87, _plane)
    t = Terrain.from_mesh(short, REGION, 1.0)  # 0.065 m short: the edge samples are filled
    assert np.isfinite(t.heights).all()
    assert t.height(100.0, 100.0) == pytest.approx(_plane(99.5, 99.5), abs=0.05)
    far = _grid(tmp_path / "far.obj", 0, 97.5, 0, 100, _plane)
    with pytest.raises(TerrainError, match=r"more than one cell \(1 m\).*spans x 0\.\.97\.5"):
        Terrain.from_mesh(far, REGION, 1.0)


def test_mesh_path_implies_the_mesh_kind_and_placement_keys_reach_the_terrain(tmp_path):
    mesh = _grid(tmp_path / "c.ply", -1, 1, -1, 1, lambda x, y: 0.1 * x)
    sc = default_scenario([f"world.terrain.mesh='{mesh}'", "world.terrain.fit='region'"])
    assert sc.world.terrain.kind == "mesh"
    t = make_terrain(sc, SeedStreams(0))
    assert t.height(75.0, 50.0) == pytest.approx(2.5, abs=1e-6)
    assert default_scenario().world.terrain.kind == "flat"
    with pytest.raises(ScenarioError, match="world.terrain.kind"):
        default_scenario([f"world.terrain.mesh='{mesh}'", "world.terrain.kind='hills'"])
    with pytest.raises(ScenarioError, match="world.terrain.scale"):
        default_scenario(
            [
                f"world.terrain.mesh='{mesh}'",
                "world.terrain.fit='region'",
                "world.terrain.scale=2.0",
            ]
        )


def test_collada_mesh_is_read(tmp_path):
    pytest.importorskip("collada")
    obj = _grid(tmp_path / "c.obj", 0, 100, 0, 100, _plane, n=11)
    dae = tmp_path / "c.dae"
    trimesh.load(obj).export(dae)
    t = Terrain.from_mesh(dae, REGION, 2.0)
    assert t.height(40.0, 60.0) == pytest.approx(_plane(40.0, 60.0), abs=1e-6)


def test_slow_set_up_steps_say_what_they_do(capsys, monkeypatch):
    monkeypatch.setattr(progress, "SLOW_NOTE_AFTER", 0.0)
    with progress.slow_note("terrain: sampling x.obj", 100):
        pass
    assert "terrain: sampling x.obj: done in" in capsys.readouterr().err


def test_shipped_real_terrain_scenario_fits_the_crater_onto_the_region():
    sc = load_scenario(SCENARIOS / "real_terrain.toml")
    assert sc.world.terrain.fit == "region"
    assert sc.world.terrain.mesh == str((MODELS / "terrains" / "crater.obj").resolve())
    t = make_terrain(sc, SeedStreams(0))
    assert np.isfinite(t.heights).all()
    slope = np.degrees(t.slope(*np.meshgrid(np.arange(1, 100.0), np.arange(1, 100.0))))
    assert 25.0 < slope.max() < 45.0  # walls steeper than the robot climbs
    assert t.height(50.0, 50.0) < t.zmax - 5.0  # the floor well below the rim
    assert t.mesh_error[0] < 0.05  # hfield within a few cm of the mesh (RMS)
