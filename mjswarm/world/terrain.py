"""The terrain: a regular height grid that is exactly the MuJoCo ``hfield`` robots drive on.

MuJoCo collides a mesh geom as its convex hull (docs/thesis-notes.md), so a terrain mesh (OBJ, STL, PLY, GLB, DAE) is
sampled straight down into a grid and becomes an ``hfield``. By default the terrain keeps the
mesh's own coordinates: a point (x, y, z) m on the mesh is at (x, y, z) in the MuJoCo world;
``mjswarm.world.mesh_placement`` moves, scales and crops it first when asked, and
``mjswarm.world.mesh_sampling`` samples it.

MuJoCo hfield facts this module relies on (measured with mujoco 4.0.1, see
tests/test_terrain.py): ``size = (rx, ry, z_top, base_z)``; x spans ``geom_x ± rx``, y spans
``geom_y ± ry``; ``z = geom_z + elevation · z_top``; the compiler rescales the elevation data to
[0, 1]; ``hfield_data`` row 0 is at −y, but the MJCF ``elevation`` attribute lists the +y row
first; each grid cell is split into two triangles along the diagonal from its (−x, −y) corner to
its (+x, +y) corner, for collisions and for ``mj_ray`` alike.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from mjswarm.progress import slow_note
from mjswarm.world.groups import COLLIDE_TERRAIN, GROUP_TERRAIN
from mjswarm.world.mesh_placement import MeshPlacement
from mjswarm.world.mesh_sampling import covered_heights, placed_triangles, rasterise_highest

if TYPE_CHECKING:
    from dm_control import mjcf

# Rubber on dry soil or asphalt: sliding mu ~0.9; MuJoCo's default torsional/rolling terms.
TERRAIN_FRICTION = (0.9, 0.005, 0.0001)
TERRAIN_RGBA = (0.42, 0.50, 0.32, 1.0)
BASE_DEPTH = 1.0  # m, thickness of the hfield's solid base below its lowest point


_LEVEL_NORMAL = np.array([-0.0, -0.0, 1.0])  # what the general formula gives on level ground


def _grid_shape(region: tuple[float, float, float, float], resolution: float) -> tuple[int, int]:
    """(nrow, ncol) of the coarsest grid over ``region`` with cells no larger than ``resolution`` m."""
    xmin, ymin, xmax, ymax = (float(v) for v in region)
    if not (xmax > xmin and ymax > ymin):
        raise ValueError(
            f"expected region (xmin, ymin, xmax, ymax) with xmax > xmin and ymax > ymin, got {region}"
        )
    if not resolution > 0:
        raise ValueError(f"expected resolution > 0 m, got {resolution}")
    ncol = max(2, int(np.ceil((xmax - xmin) / resolution - 1e-9)) + 1)
    nrow = max(2, int(np.ceil((ymax - ymin) / resolution - 1e-9)) + 1)
    return nrow, ncol


@dataclass(frozen=True, eq=False)
class Terrain:
    """Height grid over ``region = (xmin, ymin, xmax, ymax)`` m; ``heights[i, j]`` (m) is the
    surface at ``x = xmin + j·dx``, ``y = ymin + i·dy``. Between samples the surface is the
    hfield's triangles, so :meth:`height` and :meth:`normal` are what MuJoCo collides with."""

    region: tuple[float, float, float, float]
    heights: np.ndarray
    mesh_error: tuple[float, float] | None = None  # (RMS, max) m against a source mesh

    def __post_init__(self) -> None:
        region = tuple(float(v) for v in self.region)
        heights = np.array(self.heights, dtype=float)
        if heights.ndim != 2 or min(heights.shape) < 2:
            raise ValueError(
                f"expected a (nrow >= 2, ncol >= 2) height grid, got shape {heights.shape}"
            )
        if not np.all(np.isfinite(heights)):
            raise ValueError("expected finite heights")
        _grid_shape(region, 1.0)  # validates the region
        heights.setflags(write=False)
        # computed once: line-of-sight and normal queries run every tick
        object.__setattr__(self, "_zmin", float(heights.min()))
        object.__setattr__(self, "_zmax", float(heights.max()))
        object.__setattr__(self, "region", region)
        object.__setattr__(self, "heights", heights)

    @property
    def dx(self) -> float:
        """Grid spacing along x, m."""
        return (self.region[2] - self.region[0]) / (self.heights.shape[1] - 1)

    @property
    def dy(self) -> float:
        """Grid spacing along y, m."""
        return (self.region[3] - self.region[1]) / (self.heights.shape[0] - 1)

    @property
    def zmin(self) -> float:
        """Lowest point, m."""
        return self._zmin

    @property
    def zmax(self) -> float:
        """Highest point, m."""
        return self._zmax

    # ----------------------------------------------------------------- construction
    @classmethod
    def flat(
        cls, region: tuple[float, float, float, float], resolution: float, z: float = 0.0
    ) -> Terrain:
        """Level ground at height ``z`` m, cells of at most ``resolution`` m."""
        return cls(region, np.full(_grid_shape(region, resolution), float(z)))

    @classmethod
    def hills(
        cls,
        region: tuple[float, float, float, float],
        resolution: float,
        height: float,
        count: int,
        radius: float,
        rng: np.random.Generator,
    ) -> Terrain:
        """``count`` smooth Gaussian hills on level ground at z = 0, the highest point at
        ``height`` m. Centres are uniform in the region, relative amplitudes uniform in
        [0.5, 1], and each hill's standard deviation is ``radius``/2 m scaled by a uniform
        [0.75, 1.25] (so a hill has fallen to ~e⁻² of its peak ``radius`` m away)."""
        nrow, ncol = _grid_shape(region, resolution)
        xmin, ymin, xmax, ymax = region
        centres = rng.uniform((xmin, ymin), (xmax, ymax), size=(count, 2))
        amplitude = rng.uniform(0.5, 1.0, size=count)
        sigma = 0.5 * radius * rng.uniform(0.75, 1.25, size=count)
        xs, ys = np.linspace(xmin, xmax, ncol), np.linspace(ymin, ymax, nrow)
        gx = np.exp(-((xs[None, :] - centres[:, :1]) ** 2) / (2 * sigma[:, None] ** 2))  # (k, ncol)
        gy = np.exp(-((ys[None, :] - centres[:, 1:]) ** 2) / (2 * sigma[:, None] ** 2))  # (k, nrow)
        heights = np.einsum("k,ki,kj->ij", amplitude, gy, gx)
        peak = heights.max(initial=0.0)
        heights = heights * (height / peak) if peak > 0 else np.zeros((nrow, ncol))
        return cls(region, heights)

    @classmethod
    def from_mesh(
        cls,
        path: str | Path,
        region: tuple[float, float, float, float],
        resolution: float,
        placement: MeshPlacement | None = None,
    ) -> Terrain:
        """Sample a mesh file (OBJ, STL, PLY, GLB, DAE; read with trimesh, z up) straight down
        onto a grid over ``region``, keeping the highest surface at each sample. The mesh is
        first moved by ``placement`` (``mjswarm.world.mesh_placement``; None: its own
        coordinates). Grid samples the mesh misses by at most one cell (a mesh edge a little
        short of the region's, a jagged border) take the mean of their covered neighbours.
        ``mesh_error`` is then the hfield's (RMS, max) height error (m) against the mesh at the
        cell centres. Raises :class:`~mjswarm.world.mesh_sampling.TerrainError` if the file cannot be read, holds no
        triangles, has no extent in x or y, or leaves samples uncovered further in."""
        path = Path(path)
        placement = placement or MeshPlacement()
        vertices, faces = placed_triangles(path, placement, region)
        nrow, ncol = _grid_shape(region, resolution)
        xs = np.linspace(region[0], region[2], ncol)
        ys = np.linspace(region[1], region[3], nrow)
        tris = vertices[faces]
        with slow_note(f"terrain: sampling {path.name} ({len(faces):,} triangles)", nrow * ncol):
            heights = covered_heights(path, tris, xs, ys, region, resolution, placement)
            terrain = cls(region, heights)
            error = terrain._error_against(tris, xs, ys)
        object.__setattr__(terrain, "mesh_error", error)
        return terrain

    def _error_against(
        self, tris: np.ndarray, xs: np.ndarray, ys: np.ndarray
    ) -> tuple[float, float]:
        """(RMS, max) |hfield − mesh| height (m) at the grid's cell centres the mesh covers."""
        cx, cy = 0.5 * (xs[1:] + xs[:-1]), 0.5 * (ys[1:] + ys[:-1])
        if cx.size < 2 or cy.size < 2:
            return 0.0, 0.0
        truth = rasterise_highest(tris, cx, cy)
        gx, gy = np.meshgrid(cx, cy)
        ok = np.isfinite(truth)
        diff = np.asarray(self.height(gx[ok], gy[ok])) - truth[ok]
        if diff.size == 0:
            return 0.0, 0.0
        return float(np.sqrt(np.mean(diff * diff))), float(np.abs(diff).max())

    # ----------------------------------------------------------------- queries
    def _cell(self, x, y):
        """Cell corner heights and in-cell fractions (u, v) in [0, 1]; points outside the
        region are clamped to its edge."""
        nrow, ncol = self.heights.shape
        fx = np.clip((np.asarray(x, dtype=float) - self.region[0]) / self.dx, 0.0, ncol - 1)
        fy = np.clip((np.asarray(y, dtype=float) - self.region[1]) / self.dy, 0.0, nrow - 1)
        fx, fy = np.broadcast_arrays(fx, fy)
        j = np.minimum(fx.astype(int), ncol - 2)
        i = np.minimum(fy.astype(int), nrow - 2)
        h = self.heights
        return h[i, j], h[i, j + 1], h[i + 1, j], h[i + 1, j + 1], fx - j, fy - i

    def _slopes(self, x, y):
        """(dz/dx, dz/dy, z) of the hfield triangle under (x, y): the cell's diagonal runs from
        its (−x, −y) corner to its (+x, +y) corner, as in MuJoCo's hfield."""
        h00, h10, h01, h11, u, v = self._cell(x, y)  # hXY: X along +x, Y along +y
        lower = u >= v  # triangle (00, 10, 11)
        sx = np.where(lower, h10 - h00, h11 - h01) / self.dx
        sy = np.where(lower, h11 - h10, h01 - h00) / self.dy
        z = h00 + sx * self.dx * u + sy * self.dy * v
        return sx, sy, z

    def height(self, x, y) -> np.ndarray | float:
        """Surface height (m) at (x, y) m, vectorised; exactly the surface MuJoCo collides with."""
        z = self._slopes(x, y)[2]
        return float(z) if z.ndim == 0 else z

    def normal(self, x, y) -> np.ndarray:
        """(..., 3) unit up-facing normal of the hfield triangle under (x, y) m (thesis
        §3.2.3.4: the normal of the terrain triangle the robot is on)."""
        if self._zmin == self._zmax:  # level ground: every slope is +0.0, so n = (−0, −0, 1)
            shape = np.shape(x)
            if shape != np.shape(y):
                shape = np.broadcast_shapes(shape, np.shape(y))
            out = np.empty((*shape, 3))
            out[...] = _LEVEL_NORMAL
            return out
        sx, sy, _ = self._slopes(x, y)
        n = np.stack([-sx, -sy, np.ones_like(sx)], axis=-1)
        return n / np.linalg.norm(n, axis=-1, keepdims=True)

    def slope(self, x, y) -> np.ndarray | float:
        """Angle (rad) of the surface normal at (x, y) m from +z (thesis §3.2.3.7 slope limit)."""
        sx, sy, _ = self._slopes(x, y)
        a = np.arctan(np.hypot(sx, sy))
        return float(a) if a.ndim == 0 else a

    def line_of_sight(
        self, p0: np.ndarray, p1: np.ndarray, step: float | None = None
    ) -> np.ndarray:
        """Whether each segment p0[k]→p1[k] ((n, 3) m each) stays above the terrain (thesis
        §5.5: LOS is the absence of a terrain intersection). Each segment is sampled, both ends
        included, at most ``step`` m apart horizontally (default half the smaller cell size);
        touching the surface counts as visible. Returns bool (n,)."""
        p0 = np.atleast_2d(np.asarray(p0, dtype=float))
        p1 = np.atleast_2d(np.asarray(p1, dtype=float))
        if p0.shape != p1.shape:
            p0, p1 = np.broadcast_arrays(p0, p1)
        step = 0.5 * min(self.dx, self.dy) if step is None else float(step)
        if not step > 0:
            raise ValueError(f"expected step > 0 m, got {step}")
        clear = (
            np.minimum(p0[:, 2], p1[:, 2]) >= self.zmax
        )  # above every terrain point: no sampling
        if clear.all():
            return clear
        if clear.any():
            out = clear.copy()
            out[~clear] = self.line_of_sight(p0[~clear], p1[~clear], step)
            return out
        n = p0.shape[0]
        length = np.hypot(*(p1[:, :2] - p0[:, :2]).T)
        count = np.ceil(length / step).astype(int) + 1  # samples per segment, >= 1
        seg = np.repeat(np.arange(n), count)
        start = np.cumsum(count) - count
        t = (np.arange(seg.size) - start[seg]) / np.maximum(count[seg] - 1, 1)
        pts = p0[seg] + t[:, None] * (p1[seg] - p0[seg])
        tol = 1e-9 * max(1.0, self.zmax - self.zmin, abs(self.zmax), abs(self.zmin))
        below = pts[:, 2] < self._slopes(pts[:, 0], pts[:, 1])[2] - tol
        return np.bincount(seg, weights=below, minlength=n) == 0

    # ----------------------------------------------------------------- MuJoCo
    def add_to(self, root: mjcf.RootElement, name: str = "terrain") -> mjcf.Element:
        """Add this terrain to an MJCF model: an ``<hfield>`` asset named ``name`` and a static
        hfield geom (group ``GROUP_TERRAIN``, ``COLLIDE_TERRAIN`` bits) placed so that world
        coordinates equal terrain coordinates. Returns the geom.

        The elevation data goes inline in the MJCF ``elevation`` attribute (rows reversed, as
        MuJoCo reads the +y row first), so the model needs no asset files: it survives
        ``mjcf.Physics.from_mjcf_model(root)`` and
        ``mujoco.MjModel.from_xml_string(root.to_xml_string(), root.get_assets())``. A perfectly
        flat terrain becomes a plane geom instead (same surface, cheaper contacts)."""
        nrow, ncol = self.heights.shape
        xmin, ymin, xmax, ymax = self.region
        span = self.zmax - self.zmin
        if span == 0:
            # Flat ground collides as a plane: the same surface, and sphere-plane contacts cost
            # about 1/1.6 of sphere-hfield ones (measured at 50 robots, BENCHMARKS.md).
            return root.worldbody.add(
                "geom",
                name=name,
                type="plane",
                size=(0.5 * (xmax - xmin), 0.5 * (ymax - ymin), max(self.dx, self.dy)),
                pos=(0.5 * (xmin + xmax), 0.5 * (ymin + ymax), self.zmin),
                group=GROUP_TERRAIN,
                contype=COLLIDE_TERRAIN[0],
                conaffinity=COLLIDE_TERRAIN[1],
                friction=TERRAIN_FRICTION,
                rgba=TERRAIN_RGBA,
            )
        elevation = (self.heights - self.zmin) / span if span > 0 else np.zeros_like(self.heights)
        size = (0.5 * (xmax - xmin), 0.5 * (ymax - ymin), span if span > 0 else 1.0, BASE_DEPTH)
        root.asset.add(
            "hfield", name=name, nrow=nrow, ncol=ncol, size=size, elevation=elevation[::-1].ravel()
        )
        return root.worldbody.add(
            "geom",
            name=name,
            type="hfield",
            hfield=name,
            pos=(0.5 * (xmin + xmax), 0.5 * (ymin + ymax), self.zmin),
            group=GROUP_TERRAIN,
            contype=COLLIDE_TERRAIN[0],
            conaffinity=COLLIDE_TERRAIN[1],
            friction=TERRAIN_FRICTION,
            rgba=TERRAIN_RGBA,
        )
