"""Write the example terrain meshes in this folder (run: ``python models/terrains/make_examples.py``).

Both cover the thesis's 100 x 100 m region [0, 100]^2 (z up, m) with a 71 x 71 vertex grid
(9,800 triangles):

- ``depression.obj``: level ground at z = 0 with a smooth bowl 2 m deep and 15 m in radius
  around (50, 50) -- a terrain whose convex hull is wrong, for testing that terrain is an hfield.
- ``hills.stl``: five gentle Gaussian hills up to 3 m high (steepest slope about 9 degrees).

And one DEM-like mesh in its own coordinates, for ``world.terrain.fit = "region"``:

- ``crater.obj``: an impact crater in normalised units, centred on the origin: x, y in [-1, 1]
  (81 x 81 vertices, 12,800 triangles), z = elevation in the same units. A flat floor
  (radius 0.3) with a low central mound, walls rising to a raised rim at radius 0.62 and an
  ejecta blanket falling away outside, two small secondary craters, and seeded low-amplitude
  roughness (seed 14). Fitted onto a 100 m region (x 50) the floor is ~30 m across, the rim
  ~6.5 m above it, the inner walls up to ~30 degrees steep. Made procedurally by this script
  for this project (no survey data): it is covered by the project's licence.
"""

from pathlib import Path

import numpy as np
import trimesh

HERE = Path(__file__).resolve().parent
SIZE = 100.0  # m
VERTICES_PER_SIDE = 71


def grid_mesh(height) -> trimesh.Trimesh:
    """A triangulated height grid over [0, SIZE]^2 with z = height(x, y) m."""
    n = VERTICES_PER_SIDE
    x, y = np.meshgrid(np.linspace(0.0, SIZE, n), np.linspace(0.0, SIZE, n))
    vertices = np.column_stack([x.ravel(), y.ravel(), height(x, y).ravel()])
    k = np.arange(n - 1)
    corner = (k[:, None] * n + k[None, :]).ravel()  # (row, col) -> lower-left vertex index
    faces = np.concatenate(
        [
            np.column_stack([corner, corner + 1, corner + n + 1]),
            np.column_stack([corner, corner + n + 1, corner + n]),
        ]
    )
    return trimesh.Trimesh(vertices, faces, process=False)


def depression(x, y, depth: float = 2.0, radius: float = 15.0, centre=(50.0, 50.0)):
    """Raised-cosine bowl: z = -depth at the centre, 0 at and beyond ``radius`` m."""
    r = np.hypot(x - centre[0], y - centre[1])
    return np.where(r < radius, -0.5 * depth * (1.0 + np.cos(np.pi * r / radius)), 0.0)


HILLS = [  # (x, y, peak m, sigma m)
    (25.0, 30.0, 3.0, 12.0),
    (70.0, 25.0, 2.0, 9.0),
    (60.0, 70.0, 2.5, 14.0),
    (20.0, 80.0, 1.5, 8.0),
    (85.0, 85.0, 2.0, 10.0),
]


def hills(x, y):
    return sum(a * np.exp(-((x - cx) ** 2 + (y - cy) ** 2) / (2 * s**2)) for cx, cy, a, s in HILLS)


CRATER_SIDE = 81  # vertices per side of crater.obj
SECONDARY = [(0.55, -0.72, 0.1, 0.03), (-0.78, 0.35, 0.08, 0.02)]  # (x, y, radius, depth)


def crater(x, y, seed: int = 14):
    """Elevation of the crater DEM at normalised (x, y) in [-1, 1]² (see the module doc)."""
    r = np.hypot(x, y)
    floor, rim, depth, rim_height = 0.3, 0.62, 0.1, 0.03
    wall = np.clip((r - floor) / (rim - floor), 0.0, 1.0)
    inside = -depth + (depth + rim_height) * (0.5 - 0.5 * np.cos(np.pi * wall))
    outside = rim_height * np.exp(-((r - rim) / 0.18))
    z = np.where(r <= rim, inside, outside)
    z = z + 0.012 * np.exp(-((r / 0.08) ** 2))  # central mound
    for cx, cy, radius, d in SECONDARY:
        q = np.hypot(x - cx, y - cy) / radius
        z = z - np.where(q < 1, d * 0.5 * (1 + np.cos(np.pi * q)), 0.0)
    rng = np.random.default_rng(seed)
    waves = rng.normal(size=(6, 4))
    for kx, ky, phase, amp in waves:
        z = z + 0.0008 * amp * np.sin(3 * kx * x + 3 * ky * y + phase)
    return z


def crater_mesh() -> trimesh.Trimesh:
    """crater.obj: the crater DEM on an origin-centred grid over [-1, 1]²."""
    n = CRATER_SIDE
    x, y = np.meshgrid(np.linspace(-1.0, 1.0, n), np.linspace(-1.0, 1.0, n))
    vertices = np.column_stack([x.ravel(), y.ravel(), crater(x, y).ravel()])
    k = np.arange(n - 1)
    corner = (k[:, None] * n + k[None, :]).ravel()
    faces = np.concatenate(
        [
            np.column_stack([corner, corner + 1, corner + n + 1]),
            np.column_stack([corner, corner + n + 1, corner + n]),
        ]
    )
    return trimesh.Trimesh(np.round(vertices, 5), faces, process=False)


if __name__ == "__main__":
    crater_mesh().export(HERE / "crater.obj")
    grid_mesh(depression).export(HERE / "depression.obj")
    grid_mesh(hills).export(HERE / "hills.stl")
