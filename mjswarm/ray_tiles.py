"""Spatial tiles of the obstacle ray model: each ray is tested against a few geoms, not all.

A fan of 32 rays against every geom of the obstacle field (~140 with the walls in the thesis's
100 × 100 m region, §6.5.1.2) makes 4,480 ray-geom tests; against the ~5-10 geoms near the
robot, a few hundred. The region is split into square tiles; each tile lists the geoms whose
horizontal footprint lies within ``reach`` (m) of the tile, and the casts
(``mjswarm.ray_kernels``) test a ray from inside the tile against that list only.

Why a tile gives the whole model's answer (MuJoCo's ray casts, which the
kernels follow): a ray's result is the nearest hit over the geoms tested, each geom tested on
its own. A hit closer than ``reach`` from a point inside the tile lies on a geom whose
horizontal footprint is within ``reach`` of the tile, and every such geom is in the tile's
list. So for any ray from inside the tile, the nearest hit closer than ``reach`` is the same
(same distance) with the tile's geoms as with all of them; only hits farther than ``reach``
may differ (a far geom may be missing). Callers use a tile only when no hit farther than
``reach`` matters; otherwise they cast against every geom (the table's last row).
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

from mjswarm import ray_kernels

# m: tile side. Measured for the 32-ray obstacle fan (reach 6 m) in the 100 × 100 m bench field
# with MuJoCo's mj_multiRay (one model per tile): 2.5 / 5 / 10 / 20 m tiles cost 7.9 / 8.0 /
# 8.5 / 11.2 µs per cast (full model: 40 µs); 10 m tiles test ~8 geoms a ray.
TILE_SIZE = 10.0
# m: tile side for line-of-sight segments (reach 12 m: the primary sensor's 10 m plus 4σ). With
# FootprintGrid culling first, 20 m tiles were as fast as 10 m ones (mj_ray, 1,000 robots).
SEGMENT_TILE_SIZE = 20.0
_MARGIN = 1e-3  # m added to the reach when selecting a tile's geoms (rounding at tile borders)


def geom_footprints(model: mujoco.MjModel, data: mujoco.MjData) -> np.ndarray:
    """(ngeom, 4) horizontal bounding boxes (xmin, ymin, xmax, ymax) m of every geom: its local
    axis-aligned box (``geom_aabb``) turned into the world frame, so the geom lies inside it."""
    rot = data.geom_xmat.reshape(-1, 3, 3)
    box = model.geom_aabb.reshape(-1, 6)
    centre = data.geom_xpos + np.einsum("gij,gj->gi", rot, box[:, :3])
    half = np.einsum("gij,gj->gi", np.abs(rot), box[:, 3:])
    return np.concatenate([centre[:, :2] - half[:, :2], centre[:, :2] + half[:, :2]], axis=1)


class RayTiles:
    """Square tiles of side ``tile_size`` m over ``region`` (x0, y0, x1, y1) m (None: no tiles,
    every ray against every geom), each listing the geoms among ``geoms`` (ids ascending) whose
    footprint (``footprints`` (ngeom, 4), ``geom_footprints``) lies within ``reach`` m of it.

    ``ptr`` (rows + 1,) and ``cand`` are the candidate table the kernels read: row ``t`` < ``nx
    · ny`` holds tile ``t``'s geoms, row ``full_row`` all of ``geoms``; ids ascending in every
    row (MuJoCo's loop order)."""

    def __init__(
        self,
        footprints: np.ndarray,
        geoms: np.ndarray,
        region: tuple[float, float, float, float],
        reach: float,
        tile_size: float | None = TILE_SIZE,
    ) -> None:
        if tile_size is not None and not tile_size > 0:
            raise ValueError(f"expected tile_size > 0 m, got {tile_size}")
        self.reach = float(reach)
        self.size = math.inf if tile_size is None else float(tile_size)
        self.x0, self.y0 = float(region[0]), float(region[1])
        if tile_size is None:
            self.nx = self.ny = 0
        else:
            self.nx = max(1, math.ceil((region[2] - self.x0) / self.size))
            self.ny = max(1, math.ceil((region[3] - self.y0) / self.size))
        self._footprint = np.asarray(footprints, dtype=float).reshape(-1, 4)
        self._geoms = np.asarray(geoms, dtype=np.intp)
        rows = [self.geoms_in_reach(t) for t in range(self.nx * self.ny)] + [self._geoms]
        self.full_row = len(rows) - 1
        self.ptr = np.zeros(len(rows) + 1, dtype=np.intp)
        np.cumsum([len(r) for r in rows], out=self.ptr[1:])
        self.cand = np.concatenate(rows).astype(np.intp)

    def index(self, xy: np.ndarray) -> np.ndarray:
        """(n,) tile index of each point ``xy`` (n, 2) m; −1 outside the tiled region."""
        ix = np.floor((xy[:, 0] - self.x0) / self.size)
        iy = np.floor((xy[:, 1] - self.y0) / self.size)
        inside = (ix >= 0) & (ix < self.nx) & (iy >= 0) & (iy < self.ny)
        return np.where(inside, iy * self.nx + ix, -1).astype(np.intp)

    def rows_at(self, xy: np.ndarray, full: np.ndarray) -> np.ndarray:
        """(n,) candidate row to cast from each point ``xy`` (n, 2) m: its tile's; ``full_row``
        outside the region and where ``full`` (n,) bool asks for it (a ray that may need a hit
        beyond ``reach``)."""
        tile = self.index(xy)
        return np.where(full | (tile < 0), self.full_row, tile)

    def geoms_in_reach(self, tile: int) -> np.ndarray:
        """Ids of the geoms (among those the tiles were given) whose footprint is within reach
        of ``tile``, ascending."""
        iy, ix = divmod(tile, self.nx)
        x0, y0 = self.x0 + ix * self.size, self.y0 + iy * self.size
        fp = self._footprint[self._geoms]
        dx = np.maximum(np.maximum(fp[:, 0] - (x0 + self.size), x0 - fp[:, 2]), 0.0)
        dy = np.maximum(np.maximum(fp[:, 1] - (y0 + self.size), y0 - fp[:, 3]), 0.0)
        return self._geoms[np.hypot(dx, dy) <= self.reach + _MARGIN]


class FootprintGrid:
    """Where obstacle footprints are, for culling line-of-sight segments before any ray cast.

    A grid of square cells over ``region`` (x0, y0, x1, y1) m marks every cell that touches a
    geom footprint (``footprints`` (g, 4): xmin, ymin, xmax, ymax m, as ``geom_footprints``
    gives); cells outside the region count as marked. A segment can be blocked only where it
    crosses a footprint, and that point lies in the bounding box of the piece of the segment
    it is on: a segment cut into pieces at most ``piece`` m long whose pieces' boxes hold no
    marked cell crosses no footprint and needs no ray cast. A summed-area table answers each
    box with four look-ups. Measured on the 9,173 robot-detector segments of 1,000 robots in
    the bench field: 29 % still need a cast (11 % are blocked) with 0.25 m cells and 4 m
    pieces (1 m pieces: 24 %). Compiled (``ray_kernels.segments_may_cross``), the same
    answers as the array version it replaced cost 6× less (200,000 random segments: 11.9
    against 73.0 ms; with 0.5 m pieces 18.5 against 593 ms)."""

    def __init__(
        self,
        footprints: np.ndarray,
        region: tuple[float, float, float, float],
        cell: float = 0.25,
        piece: float = 4.0,
    ) -> None:
        if not (cell > 0 and piece > 0):
            raise ValueError(f"expected cell > 0 m and piece > 0 m, got {cell}, {piece}")
        x0, y0, x1, y1 = (float(v) for v in region)
        self.cell = max(float(cell), max(x1 - x0, y1 - y0) / 1024)  # at most ~1024² cells
        self.piece = float(piece)
        self.x0, self.y0 = x0, y0
        self.nx = max(1, math.ceil((x1 - x0) / self.cell))
        self.ny = max(1, math.ceil((y1 - y0) / self.cell))
        marked = np.ones((self.ny + 2, self.nx + 2), dtype=bool)  # a border ring: outside
        marked[1:-1, 1:-1] = False
        cell_index = ray_kernels.cell_index  # the cell of a coordinate, as the queries find it
        for xmin, ymin, xmax, ymax in np.asarray(footprints, dtype=float).reshape(-1, 4).tolist():
            c0 = cell_index(xmin - _MARGIN, x0, self.cell, self.nx)
            c1 = cell_index(xmax + _MARGIN, x0, self.cell, self.nx)
            r0 = cell_index(ymin - _MARGIN, y0, self.cell, self.ny)
            r1 = cell_index(ymax + _MARGIN, y0, self.cell, self.ny)
            marked[r0 : r1 + 1, c0 : c1 + 1] = True
        self.marked = marked
        # int32 (at most ~1026² marked cells): half the memory of int64, so may_cross's four
        # gathers a piece miss the cache less (~2.5× faster, measured at 400 × 400 cells)
        self._table = np.zeros((self.ny + 3, self.nx + 3), dtype=np.int32)
        self._table[1:, 1:] = marked.cumsum(axis=0).cumsum(axis=1)

    def may_cross(self, p0: np.ndarray, p1: np.ndarray) -> np.ndarray:
        """bool (m,): whether segment p0[k]→p1[k] ((m, 2) m each, horizontal) may cross a
        footprint; False only where it certainly does not (``ray_kernels.segments_may_cross``,
        one compiled pass). Any number of pieces is safe; the count only trades cost."""
        return ray_kernels.segments_may_cross(
            self._table, self.x0, self.y0, self.cell, self.nx, self.ny, self.piece, _MARGIN,
            np.ascontiguousarray(p0, dtype=float), np.ascontiguousarray(p1, dtype=float),
        )  # fmt: skip
