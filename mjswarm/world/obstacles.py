"""Obstacles: the thesis's test shapes, boundary walls, and the geometry and MJCF of both
(seeded random obstacle fields are ``mjswarm.world.obstacle_field``).

MuJoCo collides a mesh as its convex hull (docs/thesis-notes.md), so every obstacle is a union of convex
primitives (boxes and vertical cylinders). Units: metres; ``Primitive.yaw`` in radians,
``ObstacleSpec.yaw`` in degrees (scenario files).

Test shapes (thesis §6.1.1, Figs 47-50), in the shape's own frame: footprint length ``L`` along
+x, width ``W`` along +y, centred on ``spec.position``; wall thickness
``t = wall_thickness(L, W)``. **The concave opening faces -x**: a robot approaching from -x drives
into the cup.

- ``rectangular``: one L x W box (convex, Fig 47).
- ``partially_concave``: an L: the back wall (x in [L/2-t, L/2]) and one arm along -y; its
  inner corner opens towards -x and +y (Fig 48).
- ``concave``: a U (cup): back wall and both arms (Fig 49).
- ``strongly_concave``: a C trap: the U plus inward lips at the mouth (x in [-L/2, -L/2+t])
  that leave a mouth W/3 wide (Fig 50, "almost closed concave").

The pieces tile the shape without overlapping, so a shape's area is the sum of its pieces'.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Literal

import numpy as np

from mjswarm.scenario import ObstacleSpec
from mjswarm.world.groups import COLLIDE_OBSTACLE, GROUP_OBSTACLE

if TYPE_CHECKING:
    from dm_control import mjcf

__all__ = [
    "Primitive",
    "Region",
    "add_to",
    "boundary_walls",
    "covered_fraction",
    "occupied",
    "region_bounds",
    "shape_primitives",
    "signed_distance",
    "wall_thickness",
]

Region = float | tuple[float, float, float, float]
"""A square [0, s] x [0, s] m given as ``s``, or a rectangle ``(x0, y0, x1, y1)`` m."""

SINK = 0.5  # m an obstacle reaches below the lowest terrain point under it
FOOTPRINT_SPACING = 0.25  # m between terrain samples under a footprint


@dataclass(frozen=True)
class Primitive:
    """One convex collision primitive standing on the terrain.

    ``center`` (x, y) m; ``half_size`` m: a box's half length/width (along its yawed x/y), a
    cylinder's ``(radius, radius)``; ``height`` m above the terrain; ``yaw`` rad about +z.
    """

    kind: Literal["box", "cylinder"]
    center: tuple[float, float]
    half_size: tuple[float, float]
    height: float
    yaw: float = 0.0

    @property
    def area(self) -> float:
        """Footprint area, m²."""
        hx, hy = self.half_size
        return math.pi * hx * hx if self.kind == "cylinder" else 4.0 * hx * hy

    @property
    def extent(self) -> tuple[float, float]:
        """Half-extents (m) of the axis-aligned box around the footprint."""
        hx, hy = self.half_size
        if self.kind == "cylinder":
            return hx, hx
        c, s = abs(math.cos(self.yaw)), abs(math.sin(self.yaw))
        return c * hx + s * hy, s * hx + c * hy


def region_bounds(region: Region) -> tuple[float, float, float, float]:
    """``region`` as (x0, y0, x1, y1) m."""
    if isinstance(region, int | float):
        return 0.0, 0.0, float(region), float(region)
    x0, y0, x1, y1 = (float(v) for v in region)
    return x0, y0, x1, y1


# --- thesis test shapes (§6.1.1) -------------------------------------------------------------


def wall_thickness(length: float, width: float) -> float:
    """Wall thickness (m) of the concave test shapes: a tenth of the smaller side, at most 1 m."""
    return min(0.1 * min(length, width), 1.0)


def _local_boxes(
    shape: str, length: float, width: float
) -> list[tuple[float, float, float, float]]:
    """Pieces as (x0, y0, x1, y1) in the shape frame (opening towards -x)."""
    a, b = length / 2.0, width / 2.0
    t = wall_thickness(length, width)
    if shape in ("box", "rectangular"):
        return [(-a, -b, a, b)]
    back = (a - t, -b, a, b)
    lower_arm = (-a, -b, a - t, -b + t)
    upper_arm = (-a, b - t, a - t, b)
    if shape == "partially_concave":
        return [back, lower_arm]
    if shape == "concave":
        return [back, lower_arm, upper_arm]
    if shape == "strongly_concave":
        mouth = width / 6.0  # half the mouth: the mouth is W/3 wide
        return [
            back,
            lower_arm,
            upper_arm,
            (-a, -b + t, -a + t, -mouth),
            (-a, mouth, -a + t, b - t),
        ]
    raise ValueError(f"unknown obstacle shape {shape!r}")


def shape_primitives(spec: ObstacleSpec) -> list[Primitive]:
    """The convex pieces of one placed obstacle (thesis §6.1.1 shapes; see the module doc).

    A ``cylinder`` has diameter ``spec.size[0]``. Pieces are rotated by ``spec.yaw`` degrees
    about ``spec.position``.
    """
    length, width = (float(v) for v in spec.size)
    yaw = math.radians(spec.yaw)
    px, py = (float(v) for v in spec.position)
    if spec.shape == "cylinder":
        r = length / 2.0
        return [Primitive("cylinder", (px, py), (r, r), float(spec.height), yaw)]
    c, s = math.cos(yaw), math.sin(yaw)
    prims = []
    for x0, y0, x1, y1 in _local_boxes(spec.shape, length, width):
        lx, ly = (x0 + x1) / 2.0, (y0 + y1) / 2.0
        centre = (px + c * lx - s * ly, py + s * lx + c * ly)
        prims.append(
            Primitive("box", centre, ((x1 - x0) / 2.0, (y1 - y0) / 2.0), float(spec.height), yaw)
        )
    return prims


# --- geometry ---------------------------------------------------------------------------------


def signed_distance(prims: Sequence[Primitive], points: np.ndarray) -> np.ndarray:
    """Signed distance (m, negative inside) from each point (n, 2) to each primitive: (n, m)."""
    pts = np.asarray(points, dtype=float).reshape(-1, 2)
    if not prims:
        return np.full((len(pts), 0), np.inf)
    centre = np.array([p.center for p in prims])
    half = np.array([p.half_size for p in prims])
    yaw = np.array([p.yaw for p in prims])
    is_cyl = np.array([p.kind == "cylinder" for p in prims])
    c, s = np.cos(yaw), np.sin(yaw)
    dx = pts[:, None, 0] - centre[None, :, 0]
    dy = pts[:, None, 1] - centre[None, :, 1]
    qx = np.abs(c * dx + s * dy) - half[:, 0]
    qy = np.abs(-s * dx + c * dy) - half[:, 1]
    box = np.hypot(np.maximum(qx, 0.0), np.maximum(qy, 0.0)) + np.minimum(np.maximum(qx, qy), 0.0)
    cyl = np.hypot(dx, dy) - half[:, 0]
    return np.where(is_cyl, cyl, box)


def occupied(prims: Sequence[Primitive], points: np.ndarray, margin: float = 0.0) -> np.ndarray:
    """Whether each (x, y) point (n, 2) m lies inside any primitive grown by ``margin`` m: (n,)."""
    pts = np.asarray(points, dtype=float).reshape(-1, 2)
    out = np.zeros(len(pts), dtype=bool)
    chunk = max(1, 2_000_000 // max(1, len(prims)))
    for i in range(0, len(pts), chunk):
        out[i : i + chunk] = (signed_distance(prims, pts[i : i + chunk]) <= margin).any(axis=1)
    return out


def covered_fraction(prims: Sequence[Primitive], region: Region, cell: float = 0.1) -> float:
    """Fraction of the region's area covered by the union of ``prims``, on a raster of square
    cells ``cell`` m wide (a cell counts when its centre is covered)."""
    x0, y0, x1, y1 = region_bounds(region)
    nx, ny = max(1, round((x1 - x0) / cell)), max(1, round((y1 - y0) / cell))
    cx, cy = (x1 - x0) / nx, (y1 - y0) / ny
    grid = np.zeros((ny, nx), dtype=bool)
    for p in prims:
        ex, ey = p.extent
        i0, i1 = (
            max(0, int((p.center[0] - ex - x0) / cx)),
            min(nx, int((p.center[0] + ex - x0) / cx) + 1),
        )
        j0, j1 = (
            max(0, int((p.center[1] - ey - y0) / cy)),
            min(ny, int((p.center[1] + ey - y0) / cy) + 1),
        )
        if i0 >= i1 or j0 >= j1:
            continue
        xs = x0 + (np.arange(i0, i1) + 0.5) * cx
        ys = y0 + (np.arange(j0, j1) + 0.5) * cy
        gx, gy = np.meshgrid(xs, ys)
        inside = signed_distance([p], np.column_stack([gx.ravel(), gy.ravel()]))[:, 0] <= 0.0
        grid[j0:j1, i0:i1] |= inside.reshape(gx.shape)
    return float(grid.mean())


def boundary_walls(region: Region, height: float, thickness: float = 0.5) -> list[Primitive]:
    """Four walls ``thickness`` m thick and ``height`` m tall just outside the region; the
    left/right walls span the corners, so the enclosure has no gaps."""
    x0, y0, x1, y1 = region_bounds(region)
    t, mx, my = thickness / 2.0, (x0 + x1) / 2.0, (y0 + y1) / 2.0
    hx, hy = (x1 - x0) / 2.0, (y1 - y0) / 2.0
    return [
        Primitive("box", (x0 - t, my), (t, hy + thickness), height),
        Primitive("box", (x1 + t, my), (t, hy + thickness), height),
        Primitive("box", (mx, y0 - t), (hx, t), height),
        Primitive("box", (mx, y1 + t), (hx, t), height),
    ]


# --- MJCF ---------------------------------------------------------------------------------------


def _footprint_samples(p: Primitive, spacing: float = FOOTPRINT_SPACING) -> np.ndarray:
    """Points (n, 2) m covering a footprint and its outline, at most ``spacing`` m apart."""
    hx, hy = p.half_size
    nx, ny = (max(2, math.ceil(2 * h / spacing) + 1) for h in (hx, hy))
    gx, gy = np.meshgrid(np.linspace(-hx, hx, nx), np.linspace(-hy, hy, ny))
    local = np.column_stack([gx.ravel(), gy.ravel()])
    if p.kind == "cylinder":
        local = local[np.hypot(local[:, 0], local[:, 1]) <= hx]
        n = max(8, math.ceil(2 * math.pi * hx / spacing))
        ang = np.linspace(0.0, 2 * math.pi, n, endpoint=False)
        local = np.vstack([local, hx * np.column_stack([np.cos(ang), np.sin(ang)])])
    c, s = math.cos(p.yaw), math.sin(p.yaw)
    return np.asarray(p.center) + local @ np.array([[c, s], [-s, c]])


def add_to(
    root: mjcf.RootElement,
    prims: Sequence[Primitive],
    ground_height: Callable[[np.ndarray, np.ndarray], np.ndarray],
    prefix: str = "obstacle",
    rgba: Sequence[float] = (0.55, 0.45, 0.35, 1),
) -> list[mjcf.Element]:
    """Add ``prims`` as static geoms, each in its own static body of ``root.worldbody`` (group
    ``GROUP_OBSTACLE``, collision bits ``COLLIDE_OBSTACLE``), body and geom named ``{prefix}_{i}``.

    Each reaches from ``SINK`` m below the lowest terrain point under its footprint to its
    ``height`` above the highest, so it stands on uneven terrain. ``ground_height(x, y)`` m is
    vectorised over arrays of x and y (m).
    """
    contype, conaffinity = COLLIDE_OBSTACLE
    geoms = []
    for i, p in enumerate(prims):
        pts = _footprint_samples(p)
        z = np.asarray(ground_height(pts[:, 0], pts[:, 1]), dtype=float)
        bottom, top = float(z.min()) - SINK, float(z.max()) + p.height
        half_z = (top - bottom) / 2.0
        hx, hy = p.half_size
        size = [hx, half_z] if p.kind == "cylinder" else [hx, hy, half_z]
        # Each obstacle is its own static body: MuJoCo's broad phase then prunes it by its
        # body's bounding volume (measured -20 % physics time at 50 robots, BENCHMARKS.md).
        body = root.worldbody.add(
            "body",
            name=f"{prefix}_{i}",
            pos=[p.center[0], p.center[1], bottom + half_z],
            quat=[math.cos(p.yaw / 2.0), 0.0, 0.0, math.sin(p.yaw / 2.0)],
        )
        geoms.append(
            body.add(
                "geom",
                name=f"{prefix}_{i}",
                type=p.kind,
                size=size,
                group=GROUP_OBSTACLE,
                contype=contype,
                conaffinity=conaffinity,
                rgba=list(rgba),
            )
        )
    return geoms
