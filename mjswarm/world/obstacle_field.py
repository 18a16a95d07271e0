"""Seeded random obstacle fields (thesis §6.5.1.2: 10.5 % of the region covered): boxes and
cylinders placed one by one, each fully inside the region, clear of the robots' start discs and
``PASSAGE_GAP`` m from every other obstacle, so their union's area is the sum of their areas.

Lengths in m, areas in m², yaw in rad. The obstacles are ``mjswarm.world.obstacles``
primitives.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import replace

import numpy as np

from mjswarm.world.obstacles import Primitive, Region, region_bounds, signed_distance

PASSAGE_GAP = 1.5  # m between generated obstacles (a robot is ~0.6 m wide)


def _corners(p: Primitive) -> np.ndarray:
    """The four corners (4, 2) m of box ``p``'s footprint."""
    c, s = math.cos(p.yaw), math.sin(p.yaw)
    hx, hy = p.half_size
    local = np.array([[hx, hy], [-hx, hy], [-hx, -hy], [hx, -hy]])
    return np.asarray(p.center) + local @ np.array([[c, s], [-s, c]])


def _boxes_overlap(a: Primitive, b: Primitive) -> bool:
    """Separating-axis test for two yawed boxes."""
    ca, cb = _corners(a), _corners(b)
    for yaw in (a.yaw, b.yaw):
        for axis in ((math.cos(yaw), math.sin(yaw)), (-math.sin(yaw), math.cos(yaw))):
            pa, pb = ca @ axis, cb @ axis
            if pa.max() < pb.min() or pb.max() < pa.min():
                return False
    return True


def _separation(a: Primitive, b: Primitive) -> float:
    """Distance (m) between two footprints; <= 0 when they touch or overlap."""
    if a.kind == "cylinder" and b.kind == "cylinder":
        return math.dist(a.center, b.center) - a.half_size[0] - b.half_size[0]
    if a.kind == "cylinder" or b.kind == "cylinder":
        cyl, box = (a, b) if a.kind == "cylinder" else (b, a)
        return float(signed_distance([box], np.array([cyl.center]))[0, 0]) - cyl.half_size[0]
    if _boxes_overlap(a, b):
        return -1.0
    # Disjoint convex polygons: the closest pair involves a corner of one of them.
    return float(
        min(signed_distance([a], _corners(b)).min(), signed_distance([b], _corners(a)).min())
    )


def _sized_to(
    kind: str, sides: np.ndarray, deficit: float, min_size: float
) -> tuple[str, np.ndarray] | None:
    """Shrink a candidate so its area does not exceed ``deficit`` m² (None: nothing fits)."""
    area = math.pi * sides[0] ** 2 / 4.0 if kind == "cylinder" else sides[0] * sides[1]
    if area <= deficit:
        return kind, sides
    if kind == "cylinder":
        d = math.sqrt(4.0 * deficit / math.pi)
        return (
            ("cylinder", np.array([d, d]))
            if d >= min_size
            else _sized_to("box", sides, deficit, min_size)
        )
    length = max(min_size, sides[0] * math.sqrt(deficit / area))
    width = deficit / length
    if width < min_size:
        length, width = deficit / min_size, min_size
    return ("box", np.array([length, width])) if length >= min_size else None


def generate_obstacles(
    region: Region,
    density: float,
    rng: np.random.Generator,
    min_size: float,
    max_size: float,
    height: float,
    keepout: Sequence[tuple[float, float, float]] = (),
    gap: float = PASSAGE_GAP,
    max_attempts: int = 50_000,
    max_stall: int = 2_000,
) -> list[Primitive]:
    """Random boxes and cylinders covering ``density`` of the region's area (thesis §6.5.1.2:
    0.105).

    Each obstacle is a box (sides uniform in [``min_size``, ``max_size``] m, yaw uniform) or a
    cylinder (diameter uniform in the same range), with equal odds, ``height`` m tall, placed
    uniformly so that it lies fully inside the region, overlaps no ``keepout`` disc
    (x, y, radius) m, and stays at least ``gap`` m from every other obstacle (so the union's
    area is the sum of the areas, and passages remain). The last obstacle is shrunk to hit the
    target area; the shortfall is below ``min_size``² m². Raises ValueError when the target
    cannot be placed within ``max_attempts`` candidates, or ``max_stall`` candidates in a row
    were rejected (the region is full: a denser request would only run out the attempts).
    """
    x0, y0, x1, y1 = region_bounds(region)
    target = density * (x1 - x0) * (y1 - y0)
    keep = np.asarray(keepout, dtype=float).reshape(-1, 3)
    placed: list[Primitive] = []
    centres = np.zeros((0, 2))
    radii = np.zeros(0)  # circumradii, for a coarse neighbour filter
    total = 0.0
    stall = 0  # candidates rejected since the last one placed
    for _ in range(max_attempts):
        if stall >= max_stall:
            break
        stall += 1
        deficit = target - total
        if deficit < min_size * min_size:
            return placed
        kind = "box" if rng.random() < 0.5 else "cylinder"
        sides = rng.uniform(min_size, max_size, size=2)
        if kind == "cylinder":
            sides[1] = sides[0]
        yaw = float(rng.uniform(0.0, math.pi)) if kind == "box" else 0.0
        u = rng.random(2)
        sized = _sized_to(kind, sides, deficit, min_size)
        if sized is None:
            return placed
        kind, sides = sized
        half = (float(sides[0]) / 2.0, float(sides[1]) / 2.0)
        cand = Primitive(kind, (0.0, 0.0), half, float(height), yaw)
        ex, ey = cand.extent
        if 2 * ex > x1 - x0 or 2 * ey > y1 - y0:
            continue
        centre = (
            float(x0 + ex + u[0] * (x1 - x0 - 2 * ex)),
            float(y0 + ey + u[1] * (y1 - y0 - 2 * ey)),
        )
        cand = replace(cand, center=centre)
        if len(keep) and (signed_distance([cand], keep[:, :2])[:, 0] < keep[:, 2]).any():
            continue
        r = math.hypot(*cand.half_size)
        near = np.flatnonzero(np.hypot(*(centres - centre).T) < radii + r + gap)
        if any(_separation(cand, placed[i]) < gap for i in near):
            continue
        placed.append(cand)
        stall = 0
        centres = np.vstack([centres, centre])
        radii = np.append(radii, r)
        total += cand.area
    reached = total / ((x1 - x0) * (y1 - y0))
    why = (
        f"{max_stall} candidates in a row did not fit"
        if stall >= max_stall
        else f"in {max_attempts} attempts"
    )
    raise ValueError(
        f"could not place obstacle density {density:g} ({why}; reached {reached:.4f}); "
        "lower the density, gap or sizes"
    )
