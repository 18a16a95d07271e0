"""Spatial tiles of the obstacle ray model: the obstacle sensor casts against a few geoms, not all.

``mj_multiRay`` tests every body of its model for every ray, so a fan of 32 rays against the
whole obstacle field (~140 geoms with the walls in the thesis's 100 × 100 m region, §6.5.1.2)
costs ~40 µs, and against a model of the ~5-10 geoms near the robot ~8 µs (measured in the
bench field, ``mjswarm.bench``). The region is split into square tiles; each tile gets a small MjModel with only
the geoms whose footprint lies within ``reach`` (m, horizontally) of the tile. The geoms come
verbatim from the full model's MJCF text, so their compiled poses and sizes are bit for bit
the full model's (checked when a tile is built).

Why a tile gives the full model's answer (MuJoCo's ray casts, engine_ray.c): a ray's result is
the nearest hit over the geoms the model holds, each geom tested on its own (culled only by its
own bounding sphere, its body's, and the cut-off; every geom here is its own static body). A hit closer than ``reach`` from a point
inside the tile lies on a geom whose horizontal footprint is within ``reach`` of the tile, and
every such geom is in the tile's model. So for any ray from inside the tile, the nearest hit
closer than ``reach`` is the same (same distance) in both models; only hits farther than
``reach`` may differ (a far geom may be missing). Callers use a tile only when no hit farther
than ``reach`` matters; otherwise they cast against the full model.

Tiles with the same geoms share one model, and a tile with no geom in reach has none: nothing
can be hit from it. All tiles are compiled up front, so no cast waits for a compile: ~1 ms per
model, 0.1 s for the 100 + 25 models of the bench field (8 + 8 for a walled region with no
obstacles). Each model costs ~0.56 MB (mostly its MjData): +70 MB of RSS in the bench field.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from typing import Any

import mujoco
import numpy as np

from mjswarm.world.mujoco_memory import STATIC_MEMORY_KB, arena_memory

# m: tile side. Measured for the 32-ray obstacle fan (reach 6 m) in the 100 × 100 m bench field:
# 2.5 / 5 / 10 / 20 m tiles cost 7.9 / 8.0 / 8.5 / 11.2 µs per cast (full model: 40 µs) with
# 730 / 370 / 100 / 25 distinct models of ~0.56 MB each (mostly MjData), so 10 m is within
# 0.6 µs of the best at a sixth of the memory of 5 m tiles.
TILE_SIZE = 10.0
# m: tile side for line-of-sight segments (reach 12 m: the primary sensor's 10 m plus 4σ). With
# FootprintGrid culling first, 9,173 robot-detector segments at 1,000 robots take 6.2 / 6.2 /
# 6.3 / 7.0 ms with 5 / 10 / 20 / 50 m tiles (385 / 100 / 25 / 4 models) and 8.7 ms against
# the full model: 20 m tiles are as fast as 10 m ones with a quarter of the models.
SEGMENT_TILE_SIZE = 20.0
# Points per call up to which ``models_at`` finds tiles in Python floats (~0.4 µs a point)
# rather than numpy (~9 µs a call, whatever the count; equal at ~30 points).
_PER_POINT_UP_TO = 24
_MARGIN = 1e-3  # m added to the reach when selecting a tile's geoms (rounding at tile borders)

ModelData = tuple[mujoco.MjModel, mujoco.MjData]


def geom_footprints(model: mujoco.MjModel, data: mujoco.MjData) -> np.ndarray:
    """(ngeom, 4) horizontal bounding boxes (xmin, ymin, xmax, ymax) m of every geom: its local
    axis-aligned box (``geom_aabb``) turned into the world frame, so the geom lies inside it."""
    rot = data.geom_xmat.reshape(-1, 3, 3)
    box = model.geom_aabb.reshape(-1, 6)
    centre = data.geom_xpos + np.einsum("gij,gj->gi", rot, box[:, :3])
    half = np.einsum("gij,gj->gi", np.abs(rot), box[:, 3:])
    return np.concatenate([centre[:, :2] - half[:, :2], centre[:, :2] + half[:, :2]], axis=1)


class RayTiles:
    """Square tiles of side ``tile_size`` m over ``region`` (x0, y0, x1, y1) m, each with the
    static geoms of the full ray model (``model``/``data``, compiled from ``xml`` with
    ``assets``) that a ray from inside the tile can hit within ``reach`` m. Every tile is
    compiled on construction."""

    def __init__(
        self,
        xml: str,
        assets: dict[str, Any],
        model: mujoco.MjModel,
        data: mujoco.MjData,
        region: tuple[float, float, float, float],
        reach: float,
        tile_size: float = TILE_SIZE,
    ) -> None:
        if not tile_size > 0:
            raise ValueError(f"expected tile_size > 0 m, got {tile_size}")
        self.model, self.data, self.assets = model, data, assets
        self.reach, self.size = float(reach), float(tile_size)
        self.x0, self.y0 = float(region[0]), float(region[1])
        self.nx = max(1, math.ceil((region[2] - self.x0) / self.size))
        self.ny = max(1, math.ceil((region[3] - self.y0) / self.size))
        self._root = ET.fromstring(xml)
        world = self._root.find("worldbody")
        self._bodies = list(world) if world is not None else []
        self._footprint = geom_footprints(model, data)
        self._geom_of_body = self._body_geoms()
        self.fallbacks = 0  # tiles whose compiled geoms did not match the full model's
        shared: dict[tuple[int, ...], ModelData] = {}
        self.models: list[ModelData | None] = [
            self._build(tile, shared) for tile in range(self.nx * self.ny)
        ]  # per tile; None: no geom within reach
        self.built_models = len(shared)  # distinct models (memory: ~0.56 MB each)
        # Tile models with the full model last, so that tile index −1 picks the full model.
        self._table = [*self.models, (model, data)]

    def _body_geoms(self) -> list[int]:
        """The geom id of each top-level body of the MJCF (one static geom per body)."""
        ids = []
        for body in self._bodies:
            geoms = body.findall("geom")
            if body.tag != "body" or len(geoms) != 1 or len(body.findall("body")):
                raise ValueError("ray tiles need one geom per top-level body of the ray model")
            ids.append(
                mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_GEOM, geoms[0].get("name"))
            )
        if sorted(ids) != list(range(self.model.ngeom)):
            raise ValueError("ray tiles need every geom of the ray model named, one per body")
        return ids

    def index(self, xy: np.ndarray) -> np.ndarray:
        """(n,) tile index of each point ``xy`` (n, 2) m; −1 outside the tiled region."""
        ix = np.floor((xy[:, 0] - self.x0) / self.size)
        iy = np.floor((xy[:, 1] - self.y0) / self.size)
        inside = (ix >= 0) & (ix < self.nx) & (iy >= 0) & (iy < self.ny)
        return np.where(inside, iy * self.nx + ix, -1).astype(int)

    def models_at(self, xy: np.ndarray, full: np.ndarray) -> list[ModelData | None]:
        """The model and data to cast from each point ``xy`` (n, 2) m: its tile's, or None where
        no geom is within reach of the tile; the full model outside the region and where
        ``full`` (n,) bool asks for it (a ray that may need a hit beyond ``reach``)."""
        table = self._table
        if len(xy) <= _PER_POINT_UP_TO:
            points = zip(xy.tolist(), full.tolist(), strict=True)
            return [table[self._tile_of(x, y, f)] for (x, y), f in points]
        tile = np.where(full, -1, self.index(xy))
        return [table[t] for t in tile.tolist()]

    def _tile_of(self, x: float, y: float, full: bool) -> int:
        """``index`` of one point (x, y) m, −1 also where ``full``: the same tile, in Python
        floats (a NaN or infinite coordinate is outside)."""
        fx = (x - self.x0) / self.size
        fy = (y - self.y0) / self.size
        if full or not (0 <= fx < self.nx and 0 <= fy < self.ny):
            return -1
        return int(fy) * self.nx + int(fx)  # int() is floor() here: fx, fy >= 0

    def geoms_in_reach(self, tile: int) -> np.ndarray:
        """Ids (in the full model) of the geoms whose footprint is within reach of ``tile``."""
        iy, ix = divmod(tile, self.nx)
        x0, y0 = self.x0 + ix * self.size, self.y0 + iy * self.size
        fp = self._footprint
        dx = np.maximum(np.maximum(fp[:, 0] - (x0 + self.size), x0 - fp[:, 2]), 0.0)
        dy = np.maximum(np.maximum(fp[:, 1] - (y0 + self.size), y0 - fp[:, 3]), 0.0)
        return np.flatnonzero(np.hypot(dx, dy) <= self.reach + _MARGIN)

    def _build(self, tile: int, shared: dict[tuple[int, ...], ModelData]) -> ModelData | None:
        """Tile ``tile``'s model, reusing the one in ``shared`` with the same geoms."""
        keep = tuple(self.geoms_in_reach(tile).tolist())
        if not keep:
            return None
        if keep not in shared:
            shared[keep] = self._compile(keep)
        return shared[keep]

    def _compile(self, geoms: tuple[int, ...]) -> ModelData:
        """A model of only ``geoms`` (full-model ids, ascending), from the full MJCF text; the
        full model itself if the compiled geoms differ from the full model's in any bit."""
        wanted = set(geoms)
        root = ET.Element(self._root.tag, self._root.attrib)
        for child in self._root:
            if child.tag == "worldbody":
                world = ET.SubElement(root, "worldbody", child.attrib)
                world.extend(
                    b for b, g in zip(self._bodies, self._geom_of_body, strict=True) if g in wanted
                )
            elif child.tag == "size":  # an arena for this tile's bodies (mujoco_memory)
                memory = arena_memory(0, 1 + len(geoms), STATIC_MEMORY_KB)
                root.append(ET.Element("size", {**child.attrib, "memory": memory}))
            else:
                root.append(child)
        model = mujoco.MjModel.from_xml_string(ET.tostring(root, encoding="unicode"), self.assets)
        data = mujoco.MjData(model)
        mujoco.mj_forward(model, data)
        order = np.array([g for g in self._geom_of_body if g in wanted])
        if not self._same_geoms(model, data, order):
            self.fallbacks += 1
            return self.model, self.data
        return model, data

    def _same_geoms(self, model: mujoco.MjModel, data: mujoco.MjData, ids: np.ndarray) -> bool:
        """Whether the tile's geoms are the full model's geoms ``ids`` exactly (pose, shape,
        bounds, group, visibility): what ``mj_ray``/``mj_multiRay`` read."""
        full, fd = self.model, self.data
        if model.ngeom != len(ids):
            return False
        body, full_body = model.geom_bodyid, full.geom_bodyid[ids]
        pairs = (
            (data.geom_xpos, fd.geom_xpos[ids]),
            (data.geom_xmat, fd.geom_xmat[ids]),
            (data.xipos[body], fd.xipos[full_body]),
            (model.body_bvhadr[body] < 0, full.body_bvhadr[full_body] < 0),
            (model.bvh_aabb[model.body_bvhadr[body]], full.bvh_aabb[full.body_bvhadr[full_body]]),
            (model.geom_size, full.geom_size[ids]),
            (model.geom_type, full.geom_type[ids]),
            (model.geom_rbound, full.geom_rbound[ids]),
            (model.geom_aabb, full.geom_aabb[ids]),
            (model.geom_group, full.geom_group[ids]),
            (model.geom_rgba, full.geom_rgba[ids]),
        )
        return all(np.array_equal(a, b) for a, b in pairs)


class FootprintGrid:
    """Where obstacle footprints are, for culling line-of-sight segments before any ray cast.

    A grid of square cells over ``region`` (x0, y0, x1, y1) m marks every cell that touches a
    geom footprint (``footprints`` (g, 4): xmin, ymin, xmax, ymax m, as ``geom_footprints``
    gives); cells outside the region count as marked. A segment can be blocked only where it
    crosses a footprint, and that point lies in the bounding box of the piece of the segment
    it is on: a segment cut into pieces at most ``piece`` m long whose pieces' boxes hold no
    marked cell crosses no footprint and needs no ray cast. A summed-area table answers each
    box with four look-ups. Measured on the 9,173 robot-detector segments of 1,000 robots in
    the bench field: 29 % still need a cast (11 % are blocked), for ~1.0 ms per tick with
    0.25 m cells and 4 m pieces (1 m pieces: 24 % for 5 ms)."""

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
        for xmin, ymin, xmax, ymax in np.asarray(footprints, dtype=float).reshape(-1, 4):
            lo = self._cells(np.array([[xmin - _MARGIN, ymin - _MARGIN]]))
            hi = self._cells(np.array([[xmax + _MARGIN, ymax + _MARGIN]]))
            marked[lo[1][0] : hi[1][0] + 1, lo[0][0] : hi[0][0] + 1] = True
        self.marked = marked
        # int32 (at most ~1026² marked cells): half the memory of int64, so may_cross's four
        # gathers a piece miss the cache less (~2.5× faster, measured at 400 × 400 cells)
        self._table = np.zeros((self.ny + 3, self.nx + 3), dtype=np.int32)
        self._table[1:, 1:] = marked.cumsum(axis=0).cumsum(axis=1)

    def _cells(self, xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(column, row) of the bordered grid's cell holding each point ``xy`` (m, 2) m; points
        outside the region fall in the border ring."""
        return (
            self._cell_index(xy[:, 0], self.x0, self.nx),
            self._cell_index(xy[:, 1], self.y0, self.ny),
        )

    def may_cross(self, p0: np.ndarray, p1: np.ndarray) -> np.ndarray:
        """bool (m,): whether segment p0[k]→p1[k] ((m, 2) m each, horizontal) may cross a
        footprint; False only where it certainly does not.

        Column by column (1-D gathers and repeats: a row gather of an (m, 2) array costs
        ~17 ns a row, ~10× more). Any number of pieces is safe; the count only trades cost."""
        m = len(p0)
        if m == 0:
            return np.zeros(0, bool)
        x, y = p0[:, 0], p0[:, 1]
        dx, dy = p1[:, 0] - x, p1[:, 1] - y
        count = np.ceil(np.sqrt(dx * dx + dy * dy) / self.piece).astype(int)
        np.maximum(count, 1, out=count)
        first = np.cumsum(count) - count  # each segment's first piece
        k = np.arange(int(count.sum())) - first.repeat(count)  # piece of its segment
        n = count.repeat(count)
        f0, f1 = k / n, (k + 1) / n
        x, y, dx, dy = x.repeat(count), y.repeat(count), dx.repeat(count), dy.repeat(count)
        ax, bx, ay, by = x + f0 * dx, x + f1 * dx, y + f0 * dy, y + f1 * dy
        c0 = self._cell_index(np.minimum(ax, bx) - _MARGIN, self.x0, self.nx)
        c1 = self._cell_index(np.maximum(ax, bx) + _MARGIN, self.x0, self.nx) + 1
        r0 = self._cell_index(np.minimum(ay, by) - _MARGIN, self.y0, self.ny)
        r1 = self._cell_index(np.maximum(ay, by) + _MARGIN, self.y0, self.ny) + 1
        t, w = self._table.ravel(), self._table.shape[1]
        r0 *= w
        r1 *= w
        inside = t[r1 + c1] - t[r0 + c1] - t[r1 + c0] + t[r0 + c0]
        return np.logical_or.reduceat(inside > 0, first)

    def _cell_index(self, v: np.ndarray, origin: float, cells: int) -> np.ndarray:
        """Column (or row) of the bordered grid holding each coordinate ``v`` (m) along an
        axis starting at ``origin`` m with ``cells`` cells (outside: the border ring)."""
        i = np.floor((v - origin) / self.cell)
        np.clip(i, -1, cells, out=i)
        return i.astype(int) + 1
