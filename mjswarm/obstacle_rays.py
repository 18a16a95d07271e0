"""The obstacle model the sensors cast rays against: a static copy of the world's obstacles and
walls (``obstacle_ray_xml``), its geoms as columns (``GeomColumns``) cut into tiles
(``mjswarm.ray_tiles``), with the two casts the sensors make on it: the obstacle sensor's ray
fans (``cast``) and line-of-sight segments (``segment_clear``; terrain sampled on the hfield,
obstacles by ray). Both run compiled over every robot at once (``mjswarm.ray_kernels``, MuJoCo's
``mj_multiRay`` / ``mj_ray`` arithmetic for boxes and cylinders, bit for bit). Lengths in m.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np
from dm_control import mjcf

from mjswarm import ray_kernels
from mjswarm.ray_tiles import FootprintGrid, RayTiles, geom_footprints
from mjswarm.sensor_geometry import row_norms
from mjswarm.world import obstacles as obstacle_lib
from mjswarm.world.arena import World
from mjswarm.world.groups import GROUP_OBSTACLE, group_mask
from mjswarm.world.mujoco_memory import STATIC_MEMORY_KB, arena_memory

OBSTACLE_MASK = np.array(group_mask(GROUP_OBSTACLE), dtype=np.uint8)
# Segments per call from which footprint culling is used (3/4 of the segments then need no
# cast). With the compiled casts and cull it pays for big batches: the 8,761 robot-detector
# segments of 1,000 robots take 3.1 ms culled against 3.8 ms not; from 2 to 200 segments the
# two are within the noise (~65-140 µs a call, most of it the call's numpy steps).
CULL_FROM = 40


def obstacle_ray_xml(world: World) -> tuple[str, dict]:
    """MJCF text and assets of a model holding only the world's obstacles and walls, each a
    static body with one geom (``mjswarm.world.obstacles.add_to``).

    The casts read this copy's geoms (``GeomColumns``), never the world's robots, so a cast
    costs the same at 5 or 1,000 robots."""
    root = mjcf.RootElement(model="obstacle_rays")
    # Static geoms only, so no contacts: a small arena instead of MuJoCo's default 13 MB per
    # MjData, plus the broad phase's buffer for the world body and one per obstacle.
    root.size.memory = arena_memory(0, 1 + len(world.obstacles), STATIC_MEMORY_KB)
    if world.obstacles:
        obstacle_lib.add_to(root, world.obstacles, world.terrain.height)
    return root.to_xml_string(), root.get_assets()


def compiled(xml: str, assets: dict) -> tuple[mujoco.MjModel, mujoco.MjData]:
    """The model of MJCF ``xml`` (with its ``assets``) and its data, forwarded once: the
    obstacles are static, so their poses hold for the whole run."""
    model = mujoco.MjModel.from_xml_string(xml, assets)
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    return model, data


def ray_geoms(model: mujoco.MjModel) -> np.ndarray:
    """Ids (ascending) of the geoms of ``model`` that ``mj_ray`` masked with OBSTACLE_MASK
    tests (``ray_eliminate``: visible, in the obstacle group; static geoms included). Raises
    ValueError for one that is not a box or a cylinder, which the kernels do not cast."""
    groups = np.clip(model.geom_group, 0, len(OBSTACLE_MASK) - 1)
    alpha = model.geom_rgba[:, 3].copy()
    mat = model.geom_matid
    alpha[mat >= 0] = model.mat_rgba[mat[mat >= 0], 3]
    ids = np.flatnonzero((OBSTACLE_MASK[groups] > 0) & (alpha != 0))
    kinds = model.geom_type[ids]
    odd = ids[(kinds != ray_kernels.BOX) & (kinds != ray_kernels.CYLINDER)]
    if len(odd):
        raise ValueError(
            f"obstacle ray model: geom {int(odd[0])} is of type {int(model.geom_type[odd[0]])};"
            " expected boxes and cylinders only"
        )
    return ids


@dataclass(frozen=True)
class GeomColumns:
    """The ray-cast fields of every geom of a forwarded model, as the kernels read them:
    ``kind`` (g,) MuJoCo geom type, ``pos`` (g, 3) m, ``mat`` (g, 9) row-major rotation,
    ``size`` (g, 3) m, ``rbound`` (g,) m (bounding-sphere radius)."""

    kind: np.ndarray
    pos: np.ndarray
    mat: np.ndarray
    size: np.ndarray
    rbound: np.ndarray

    @classmethod
    def of(cls, model: mujoco.MjModel, data: mujoco.MjData) -> GeomColumns:
        def column(a: np.ndarray, dtype: type) -> np.ndarray:
            out = np.ascontiguousarray(a, dtype=dtype).copy()
            out.setflags(write=False)
            return out

        return cls(
            column(model.geom_type, np.intp),
            column(data.geom_xpos, float),
            column(data.geom_xmat, float),
            column(model.geom_size, float),
            column(model.geom_rbound, float),
        )


class ObstacleRays:
    """The world's obstacle model (``model``, ``data``, its geoms as ``geoms``) and its tiles:
    ``tiles`` (``tile_size`` m) list every obstacle within ``tile_reach`` m of a robot standing
    in them, for the obstacle sensor's fans; ``segment_tiles`` (``segment_tile_size`` m) every
    obstacle within ``segment_reach`` m, for line-of-sight segments, which ``footprints`` culls
    first. A size of None casts against every geom (and tests every segment): the answers
    are the same either way."""

    def __init__(
        self,
        world: World,
        tile_reach: float,
        segment_reach: float,
        tile_size: float | None,
        segment_tile_size: float | None,
    ) -> None:
        self.terrain = world.terrain
        xml, assets = obstacle_ray_xml(world)
        self.model, self.data = compiled(xml, assets)
        self.geoms = g = GeomColumns.of(self.model, self.data)
        self.tile_reach = tile_reach
        self.segment_reach = segment_reach
        cast = ray_geoms(self.model)
        region = self.terrain.region
        fp = geom_footprints(self.model, self.data)
        self.tiles = RayTiles(fp, cast, region, tile_reach, tile_size)
        self.segment_tiles = RayTiles(fp, cast, region, segment_reach, segment_tile_size)
        self.footprints = None if segment_tile_size is None else FootprintGrid(fp[cast], region)
        # load (or compile) both kernels now, not on the first tick: ~0.3 s from numba's cache
        none = np.zeros((0, 3))
        self.cast(none, np.zeros((0, 1, 3)), np.zeros(0), np.zeros((0, 1)), np.zeros(0, bool))
        ray_kernels.segments_blocked(
            g.kind, g.pos, g.mat, g.size, self.segment_tiles.ptr, self.segment_tiles.cand,
            np.zeros(0, np.intp), none, none, np.zeros(0),
        )  # fmt: skip
        if self.footprints is not None:
            self.footprints.may_cross(none[:, :2], none[:, :2])

    def cast(
        self,
        origins: np.ndarray,
        vec: np.ndarray,
        cutoff: np.ndarray,
        eff: np.ndarray,
        on: np.ndarray,
    ) -> tuple[np.ndarray, np.ndarray]:
        """Nearest geom (−1: none) and distance (m, −1: none) along each ray (n, k) of the
        robots marked ``on`` (n,) bool, cast with per-robot ``cutoff`` (n,) m, as
        ``mj_multiRay`` answers. A robot's tile is used when no noisy range ``eff`` (n, k) m of
        its rays exceeds the tile reach, else every geom."""
        n, k = vec.shape[:2]
        geomid = np.full((n, k), -1, dtype=np.intp)
        dist = np.full((n, k), -1.0)
        row = self.tiles.rows_at(origins[:, :2], eff.max(axis=1) > self.tile_reach)
        row[~on] = -1
        g = self.geoms
        ray_kernels.cast_fans(
            g.kind, g.pos, g.mat, g.size, g.rbound, self.tiles.ptr, self.tiles.cand, row,
            np.ascontiguousarray(origins, dtype=float), np.ascontiguousarray(vec, dtype=float),
            np.ascontiguousarray(cutoff, dtype=float), geomid, dist,
        )  # fmt: skip
        return geomid, dist

    def segment_clear(self, p0: np.ndarray, p1: np.ndarray, obstacles: bool = True) -> np.ndarray:
        """(m,3),(m,3) → bool (m,): nothing (terrain, or obstacles too when ``obstacles``)
        blocks the segment.

        A segment that may cross an obstacle footprint (FootprintGrid) is cast, as ``mj_ray``
        answers, against the segment tile of its start where it is short enough for the tile,
        else against every geom; the others are clear."""
        if len(p0) == 0:
            return np.zeros(0, bool)
        clear = np.asarray(self.terrain.line_of_sight(p0, p1), dtype=bool)
        if not obstacles:
            return clear
        todo = np.flatnonzero(clear)
        if self.footprints is not None and len(todo) >= CULL_FROM:
            todo = todo[self.footprints.may_cross(p0[todo, :2], p1[todo, :2])]
        every = len(todo) == len(p0)  # every segment is cast: no gathered copies
        start = np.ascontiguousarray(p0 if every else p0[todo], dtype=float)
        v = (p1 if every else p1[todo]) - start
        length = row_norms(v)
        real = length >= 1e-9
        if not real.all():
            todo, v, length, start = todo[real], v[real], length[real], start[real]
        tiles = self.segment_tiles
        row = tiles.rows_at(start[:, :2], np.hypot(v[:, 0], v[:, 1]) > self.segment_reach)
        g = self.geoms
        blocked = ray_kernels.segments_blocked(
            g.kind, g.pos, g.mat, g.size, tiles.ptr, tiles.cand, row, start,
            np.ascontiguousarray(v / length[:, None]), np.ascontiguousarray(length, dtype=float),
        )  # fmt: skip
        clear[todo[blocked]] = False
        return clear
