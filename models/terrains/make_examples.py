"""Write the example terrain meshes in this folder (run: ``python models/terrains/make_examples.py``).

Both cover the thesis's 100 x 100 m region [0, 100]^2 (z up, m) with a 71 x 71 vertex grid
(9,800 triangles):

- ``depression.obj``: level ground at z = 0 with a smooth bowl 2 m deep and 15 m in radius
  around (50, 50) -- a terrain whose convex hull is wrong, for testing that terrain is an hfield.
- ``hills.stl``: five gentle Gaussian hills up to 3 m high (steepest slope about 9 degrees).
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


if __name__ == "__main__":
    grid_mesh(depression).export(HERE / "depression.obj")
    grid_mesh(hills).export(HERE / "hills.stl")
