"""The scenario's world section (``[world]``): the region, its terrain (flat, hills or a
mesh), obstacles (placed thesis shapes and a seeded random field) and banned regions.

Lengths in m, angles in degrees, times in s; each number's range is in
``mjswarm.scenario_limits``. ``mjswarm.scenario`` assembles the sections into a Scenario.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Literal

from mjswarm.config_schema import rng
from mjswarm.scenario_limits import (
    MAX_ANGLE,
    MAX_DURATION,
    MAX_ELEVATION,
    MAX_MAGNITUDE,
    MAX_OBSTACLE_HEIGHT,
    MAX_RANGE,
    MAX_SEED,
    MAX_WORLD_SIZE,
    MIN_RESOLUTION,
    MIN_WORLD_SIZE,
)

MESH_COORDINATE = 1e8  # m: the largest mesh coordinate a placement key may name


@dataclass(frozen=True)
class TerrainConfig:
    """Terrain: ``flat``, seeded smooth ``hills``, or a user ``mesh`` (OBJ/STL/PLY/GLB/DAE).

    ``kind`` defaults to ``mesh`` when a ``mesh`` path is given, else ``flat``. ``resolution`` is
    the hfield cell size in m. ``mesh`` is resolved relative to the scenario file. ``height`` is
    the hills' peak height in m, ``hills`` their count, ``seed`` their seed (None: derived from
    ``run.seed``).

    Mesh placement (``mjswarm.world.mesh_placement``), in this order: ``crop`` (x0, y0, x1, y1)
    keeps the part of the mesh over that rectangle (mesh units); ``scale`` multiplies x, y and z;
    ``fit = "region"`` instead scales x, y and z by one factor and translates x, y so the mesh's
    (cropped) x/y extent covers the region, centred; ``z_scale`` multiplies heights (vertical
    exaggeration); ``offset`` (dx, dy, dz) m is added last.
    """

    kind: Literal["flat", "hills", "mesh"] | None = None
    mesh: str | None = None
    resolution: float = field(default=1.0, metadata=rng(ge=MIN_RESOLUTION, le=MAX_WORLD_SIZE))
    height: float = field(default=4.0, metadata=rng(ge=0, le=MAX_ELEVATION))
    hills: int = field(default=6, metadata=rng(ge=0, le=1000))
    hill_radius: float = field(default=15.0, metadata=rng(gt=0, le=MAX_WORLD_SIZE))
    seed: int | None = field(default=None, metadata=rng(ge=0, le=MAX_SEED))
    fit: Literal["none", "region"] = "none"
    # mesh coordinates may be UTM-like (easting/northing in the millions of metres)
    offset: tuple[float, float, float] = field(
        default=(0.0, 0.0, 0.0), metadata=rng(ge=-MESH_COORDINATE, le=MESH_COORDINATE)
    )
    scale: float = field(default=1.0, metadata=rng(gt=0, le=MAX_MAGNITUDE))
    z_scale: float = field(default=1.0, metadata=rng(gt=0, le=MAX_MAGNITUDE))
    crop: tuple[float, float, float, float] | None = field(
        default=None, metadata=rng(ge=-MESH_COORDINATE, le=MESH_COORDINATE)
    )

    def __post_init__(self) -> None:
        if self.kind is None:  # implied by whether a mesh is given
            object.__setattr__(self, "kind", "mesh" if self.mesh else "flat")

    def check(self) -> list[tuple[str, str]]:
        if self.kind == "mesh" and not self.mesh:
            return [("mesh", "expected a mesh file path when kind = 'mesh'")]
        if self.mesh and self.kind != "mesh":
            return [("kind", "expected 'mesh' (or no kind) when a mesh file is given")]
        if self.fit == "region" and self.scale != 1.0:
            return [("scale", "expected no scale with fit = 'region' (the fit sets the scale)")]
        if self.crop is not None and not (
            self.crop[2] > self.crop[0] and self.crop[3] > self.crop[1]
        ):
            return [
                ("crop", f"expected (x0, y0, x1, y1) with x1 > x0 and y1 > y0, got {self.crop}")
            ]
        return []


@dataclass(frozen=True)
class ObstacleSpec:
    """One placed obstacle. ``shape``: a primitive (``box``, ``cylinder``) or a thesis test
    shape (Figs 47-50). ``position`` (x, y) m; ``size`` (length, width) m of the footprint
    (for a cylinder: (diameter, diameter)); ``height`` m; ``yaw`` degrees."""

    shape: Literal[
        "box", "cylinder", "rectangular", "partially_concave", "concave", "strongly_concave"
    ] = "box"
    position: tuple[float, float] = field(default=(0.0, 0.0), metadata=rng(ge=0, le=MAX_WORLD_SIZE))
    size: tuple[float, float] = field(default=(2.0, 2.0), metadata=rng(gt=0, le=MAX_WORLD_SIZE))
    height: float = field(default=1.0, metadata=rng(gt=0, le=MAX_OBSTACLE_HEIGHT))
    yaw: float = field(default=0.0, metadata=rng(ge=-MAX_ANGLE, le=MAX_ANGLE))


@dataclass(frozen=True)
class ObstaclesConfig:
    """``density`` is the fraction of the region's area covered by generated obstacles
    (thesis §6.5.1.2: 0.105). Generated obstacles are boxes/cylinders with footprint sides
    in [``min_size``, ``max_size``] m, kept ``clearance`` m away from robot start positions.
    ``walls`` adds boundary walls of ``wall_height`` m."""

    density: float = field(default=0.0, metadata=rng(ge=0, lt=0.6))
    seed: int | None = field(default=None, metadata=rng(ge=0, le=MAX_SEED))
    min_size: float = field(default=1.0, metadata=rng(ge=0.05, le=MAX_WORLD_SIZE))
    max_size: float = field(default=5.0, metadata=rng(ge=0.05, le=MAX_WORLD_SIZE))
    height: float = field(default=1.5, metadata=rng(gt=0, le=MAX_OBSTACLE_HEIGHT))
    clearance: float = field(default=4.0, metadata=rng(ge=0, le=MAX_WORLD_SIZE))
    walls: bool = True
    wall_height: float = field(default=1.5, metadata=rng(gt=0, le=MAX_OBSTACLE_HEIGHT))
    items: tuple[ObstacleSpec, ...] = ()

    def check(self) -> list[tuple[str, str]]:
        if self.min_size > self.max_size:
            return [("min_size", f"expected at most max_size {self.max_size}, got {self.min_size}")]
        return []


@dataclass(frozen=True)
class BannedRegion:
    """An axis-aligned region (x0, y0, x1, y1) in m, banned from ``start`` to ``stop`` s
    (thesis §3.2.2.7: banned only during configured time windows)."""

    rect: tuple[float, float, float, float] = field(
        default=(0.0, 0.0, 1.0, 1.0), metadata=rng(ge=-MAX_RANGE, le=MAX_RANGE)
    )
    start: float = field(default=0.0, metadata=rng(ge=0, le=MAX_DURATION))
    stop: float = field(default=math.inf, metadata=rng(gt=0, le=MAX_DURATION, inf=True))

    def check(self) -> list[tuple[str, str]]:
        x0, y0, x1, y1 = self.rect
        if x1 <= x0 or y1 <= y0:
            return [("rect", "expected (x0, y0, x1, y1) with x1 > x0 and y1 > y0")]
        if self.stop <= self.start:
            return [("stop", f"expected a time after start {self.start}, got {self.stop}")]
        return []


@dataclass(frozen=True)
class WorldConfig:
    """The region is the square [0, ``size``] × [0, ``size``] m (thesis: 100 × 100 m)."""

    size: float = field(default=100.0, metadata=rng(ge=MIN_WORLD_SIZE, le=MAX_WORLD_SIZE))
    terrain: TerrainConfig = TerrainConfig()
    obstacles: ObstaclesConfig = ObstaclesConfig()
    banned: tuple[BannedRegion, ...] = ()
