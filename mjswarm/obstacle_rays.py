"""The obstacle model the sensors cast rays against: a static copy of the world's obstacles and
walls (``obstacle_ray_xml``), cut into tiles (``mjswarm.ray_tiles``), with the two casts the
sensors make on it: the obstacle sensor's ray fans (``cast``) and line-of-sight segments
(``segment_clear``; terrain sampled on the hfield, obstacles by ``mj_ray``).

Rays are masked to the obstacle group: rays that may hit the hfield cost ~30× more
(docs/thesis-notes.md). Where every geom of the model is in the group (always, for the models
``obstacle_ray_xml`` writes) the mask passes no geom MuJoCo would not test anyway, so no mask
is passed: the same answers, ~0.5 µs less a call (the binding converts the mask array every
call; a whole mj_ray is ~1.2 µs). Lengths in m. A tile answers exactly as the whole model does.
"""

from __future__ import annotations

import mujoco
import numpy as np
from dm_control import mjcf

from mjswarm.ray_tiles import FootprintGrid, RayTiles, geom_footprints
from mjswarm.sensor_geometry import row_norms
from mjswarm.world import obstacles as obstacle_lib
from mjswarm.world.arena import World
from mjswarm.world.groups import GROUP_OBSTACLE, group_mask
from mjswarm.world.mujoco_memory import STATIC_MEMORY_KB, arena_memory

OBSTACLE_MASK = np.array(group_mask(GROUP_OBSTACLE), dtype=np.uint8)
# Segments per call from which footprint culling pays: it costs ~55 µs per call and saves ~1.5 µs
# per segment (measured: 3/4 of the segments need no mj_ray, one costs ~2 µs with its loop).
CULL_FROM = 40


def obstacle_ray_xml(world: World) -> tuple[str, dict]:
    """MJCF text and assets of a model holding only the world's obstacles and walls, each a
    static body with one geom (``mjswarm.world.obstacles.add_to``).

    ``mj_ray``/``mj_multiRay`` test every geom of a model, masked ones included, so casting the
    obstacle sensor against the full world costs more with every robot; against this static
    copy (and its tiles, ``mjswarm.ray_tiles``) it costs the same at 5 or 1,000 robots."""
    root = mjcf.RootElement(model="obstacle_rays")
    # Static geoms only, so no contacts: a small arena instead of MuJoCo's default 13 MB per
    # MjData (this model is cut into up to ~100 tiles, mjswarm.ray_tiles, each sized again for
    # its own bodies), plus the broad phase's buffer for the world body and one per obstacle.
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


def ray_mask(model: mujoco.MjModel) -> np.ndarray | None:
    """The geom-group mask to cast on ``model`` with: None (no mask) where OBSTACLE_MASK keeps
    every geom of it (MuJoCo clamps a geom's group to 0-5 before looking it up), else
    OBSTACLE_MASK. Tiles of the model (``RayTiles``) hold some of its geoms, groups unchanged."""
    groups = np.clip(model.geom_group, 0, len(OBSTACLE_MASK) - 1)
    return None if OBSTACLE_MASK[groups].all() else OBSTACLE_MASK


class ObstacleRays:
    """The world's obstacle model (``model``, ``data``) and its tiles: ``tiles`` (``tile_size``
    m) hold every obstacle within ``tile_reach`` m of a robot standing in them, for the
    obstacle sensor's fans; ``segment_tiles`` (``segment_tile_size`` m) every obstacle within
    ``segment_reach`` m, for line-of-sight segments, which ``footprints`` culls first. A size of
    None casts against the whole obstacle model (and tests every segment): the answers are
    the same either way."""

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
        self.mask = ray_mask(self.model)
        self.tile_reach = tile_reach
        self.segment_reach = segment_reach
        ray = (xml, assets, self.model, self.data, self.terrain.region)
        self.tiles = self.segment_tiles = self.footprints = None
        if tile_size is not None:
            self.tiles = RayTiles(*ray, self.tile_reach, tile_size)
        if segment_tile_size is not None:
            self.segment_tiles = RayTiles(*ray, self.segment_reach, segment_tile_size)
            self.footprints = FootprintGrid(
                geom_footprints(self.model, self.data), self.terrain.region
            )

    def cast(
        self,
        origins: np.ndarray,
        vec: np.ndarray,
        cutoff: np.ndarray,
        eff: np.ndarray,
        on: np.ndarray,
    ) -> tuple[np.ndarray, np.ndarray]:
        """Nearest geom (−1: none) and distance (m, −1: none) along each ray (n, k) of the
        robots marked ``on`` (n,) bool, cast with per-robot ``cutoff`` (n,) m. A robot's tile
        model is used when no noisy range ``eff`` (n, k) m of its rays exceeds the tile reach;
        a tile with nothing in reach needs no cast at all."""
        n, k = vec.shape[:2]
        geomid = np.full((n, k), -1, dtype=np.int32)
        dist = np.full((n, k), -1.0)
        full = (self.model, self.data)
        if self.tiles is None:
            models = [full] * n
        else:
            models = self.tiles.models_at(origins[:, :2], eff.max(axis=1) > self.tile_reach)
        if not on.all():
            models = [md if ok else None for md, ok in zip(models, on.tolist(), strict=True)]
        rays = zip(
            models, origins, vec.reshape(n, 3 * k), geomid, dist, cutoff.tolist(), strict=True
        )
        mask = self.mask
        for md, o, v, g, d, c in rays:
            if md is not None:
                mujoco.mj_multiRay(md[0], md[1], o, v, mask, 1, -1, g, d, None, k, c)
        return geomid, dist

    def segment_clear(self, p0: np.ndarray, p1: np.ndarray, obstacles: bool = True) -> np.ndarray:
        """(m,3),(m,3) → bool (m,): nothing (terrain, or obstacles too when ``obstacles``)
        blocks the segment.

        A segment that may cross an obstacle footprint (FootprintGrid) is tested with one
        mj_ray, against the segment tile of its start where it is short enough for the tile
        (RayTiles), else against the whole obstacle model; the others are clear."""
        if len(p0) == 0:
            return np.zeros(0, bool)
        clear = np.asarray(self.terrain.line_of_sight(p0, p1), dtype=bool)
        if not obstacles:
            return clear
        todo = np.flatnonzero(clear)
        if self.footprints is not None and len(todo) >= CULL_FROM:
            todo = todo[self.footprints.may_cross(p0[todo, :2], p1[todo, :2])]
        start = np.ascontiguousarray(p0) if len(todo) == len(p0) else p0[todo]  # all: no copy
        v = (p1 if len(todo) == len(p1) else p1[todo]) - start
        length = row_norms(v)
        real = length >= 1e-9
        if not real.all():
            todo, v, length, start = todo[real], v[real], length[real], start[real]
        full = (self.model, self.data)
        if self.segment_tiles is None:
            models = [full] * len(todo)
        else:
            long = np.hypot(v[:, 0], v[:, 1]) > self.segment_reach
            models = self.segment_tiles.models_at(start[:, :2], long)
        gid = np.zeros(1, dtype=np.int32)
        blocked = []
        # Rows by iteration, lengths as floats, blocked ones gathered: ~9 % less than indexing
        # each row (3,043 segments, 1,000 robots). One mj_multiRay per start and tile (cut-off
        # the longest) gives the same verdicts and hit distances (293,000 segments checked) but
        # is no cheaper: ~3.8 segments a start, 0.111 s against 0.102 s for 30,972 segments.
        segments = zip(
            todo.tolist(), models, start, v / length[:, None], length.tolist(), strict=True
        )
        mask = self.mask
        for j, md, s, u, far in segments:
            if md is not None and 0 <= mujoco.mj_ray(md[0], md[1], s, u, mask, 1, -1, gid) < far:
                blocked.append(j)
        clear[blocked] = False
        return clear
