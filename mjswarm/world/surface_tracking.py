"""How well robots follow the true terrain mesh (not only the hfield made from it).

The hfield is the mesh sampled on a grid (``mjswarm.world.terrain``); between samples it is
flat triangles, so on a rough mesh a wheel may ride above or sink below the real surface. The
check: for every recorded pose of an upright robot, axle height − mesh height under the axle −
wheel radius (m), which is 0 for a robot standing on level mesh ground and r·(1/cos θ − 1) on a
slope θ (1.5 cm at 30°).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from scipy.interpolate import RegularGridInterpolator

from mjswarm.robot import WHEEL_RADIUS
from mjswarm.scenario import Scenario
from mjswarm.world.mesh_placement import MeshPlacement, place
from mjswarm.world.mesh_sampling import load_triangles, rasterise_highest

SAMPLE_STEP = 0.05  # m: the mesh is sampled this finely around the poses, then interpolated


def placed_triangles(scenario: Scenario) -> np.ndarray:
    """The scenario's terrain mesh triangles (nf, 3, 3) in world coordinates (m), placed as the
    terrain placed them."""
    cfg = scenario.world.terrain
    region = (0.0, 0.0, scenario.world.size, scenario.world.size)
    if cfg.mesh is None:
        raise ValueError("expected a mesh terrain (world.terrain.mesh)")
    vertices, faces = load_triangles(Path(cfg.mesh))
    placement = MeshPlacement(cfg.fit, cfg.offset, cfg.scale, cfg.z_scale, cfg.crop)
    vertices, faces = place(vertices, faces, placement, region)
    return vertices[faces]


def mesh_height(tris: np.ndarray, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Mesh surface height (m) under points (x, y) (k,) m: the mesh sampled every
    ``SAMPLE_STEP`` m over the points' bounding box and interpolated linearly; NaN off the
    mesh."""
    x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
    pad = 2 * SAMPLE_STEP
    xs = np.arange(x.min() - pad, x.max() + pad + SAMPLE_STEP, SAMPLE_STEP)
    ys = np.arange(y.min() - pad, y.max() + pad + SAMPLE_STEP, SAMPLE_STEP)
    grid = rasterise_highest(tris, xs, ys)  # (len(ys), len(xs))
    grid = np.where(np.isfinite(grid), grid, np.nan)
    return RegularGridInterpolator((ys, xs), grid)(np.column_stack([y, x]))


def tracking_errors(
    tris: np.ndarray, positions: np.ndarray, up_z: np.ndarray, cos_tip: float
) -> np.ndarray:
    """Axle height − mesh height − wheel radius (m) for the axle ``positions`` (..., 3) of
    robots whose chassis up axis has z component ``up_z`` (...) above ``cos_tip`` (upright)."""
    p = np.asarray(positions, dtype=float).reshape(-1, 3)
    upright = np.asarray(up_z, dtype=float).reshape(-1) > cos_tip
    p = p[upright]
    if len(p) == 0:
        return np.zeros(0)
    return p[:, 2] - mesh_height(tris, p[:, 0], p[:, 1]) - WHEEL_RADIUS
