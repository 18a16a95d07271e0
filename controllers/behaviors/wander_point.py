"""Adaptive wander's next wander point (thesis §3.2.3.5.2, the algorithm "Adaptive Next
Wander Direction Generation", no target map): steps 1-4 in one robot's rows of the swarm's maps.

1. free cells: expanding-ring search of the coverage map around the robot's cell (depth 1, 2, …,
   Fig 26; rings are clipped at the region boundary) for cells with no entry whose obstacle-map
   cell (the one holding the cell centre) is also empty, until ``enough`` were found at a depth
   ≥ ``min_depth`` or ``max_depth`` is searched; the candidates are the cell centres;
2. angle check: keep candidates within α_w_thr of the robot's current direction (Fig 31);
3. obstacle crash check: in the robot–wander-point rectangle (RWPR, Fig 29) count the
   obstacle-map rows holding an obstacle entry inside the rectangle; drop the candidate when
   susceptible rows / rows exceeds the threshold (Fig 30);
4. pick one of the rest uniformly at random (one draw from the robot's own generator).

Step 5 (hold the point for t_est) is :mod:`controllers.behaviors.adaptive_wander`'s.
"""

from __future__ import annotations

import functools
from typing import TYPE_CHECKING

import numpy as np

from controllers.fields import point_distances, vector_length
from controllers.maps import MapRow, RobotMaps

if TYPE_CHECKING:
    from mjswarm.scenario_behaviors import BehaviorsConfig


@functools.lru_cache(maxsize=256)
def ring_offsets(depth: int) -> np.ndarray:
    """Cell offsets (8·depth, 2) at Chebyshev distance ``depth`` (one square search ring)."""
    r = np.arange(-depth, depth + 1)
    top = np.stack([r, np.full_like(r, depth)], axis=1)
    bottom = np.stack([r, np.full_like(r, -depth)], axis=1)
    inner = np.arange(-depth + 1, depth)
    left = np.stack([np.full_like(inner, -depth), inner], axis=1)
    right = np.stack([np.full_like(inner, depth), inner], axis=1)
    out = np.concatenate([top, right, bottom, left])
    out.flags.writeable = False
    return out


@functools.lru_cache(maxsize=256)
def ring_cells(depth: int) -> tuple[tuple[int, int], ...]:
    """:func:`ring_offsets` as (di, dj) int pairs, in the same order."""
    return tuple((di, dj) for di, dj in ring_offsets(depth).tolist())


def free_cells(
    coverage: MapRow,
    obstacle: MapRow,
    robot_xy: np.ndarray,
    min_depth: int,
    max_depth: int,
    enough: int,
    target: MapRow | None = None,
) -> np.ndarray:
    """Centres (k, 2) m of free cells found by the expanding-ring search (step 1) in one
    robot's maps (its rows).

    Cell by cell in plain ints and floats (a ring has 8·depth cells of a small grid): the
    candidates come in ring order, depth by depth.
    """
    grid, ogrid = coverage.grid, obstacle.grid
    m = grid.cells
    x, y = np.asarray(robot_xy, dtype=float)[:2].tolist()
    i0, j0 = grid.index_one(x), grid.index_one(y)
    cov, obs = coverage.counts, obstacle.counts
    tar = None if target is None else target.counts
    found: list[tuple[float, float]] = []
    for depth in range(1, max_depth + 1):
        inside = False
        for di, dj in ring_cells(depth):
            i, j = i0 + di, j0 + dj
            if not (0 <= i < m and 0 <= j < m):
                continue  # rings are clipped at the region boundary
            inside = True
            if cov.item(i, j) != 0 or (tar is not None and tar.item(i, j) != 0):
                continue
            cx, cy = grid.center_one(i, j)
            if obs.item(ogrid.index_one(cx), ogrid.index_one(cy)) == 0:
                found.append((cx, cy))
        if not inside:
            break  # the whole grid has been searched
        if depth >= min_depth and len(found) >= enough:
            break
    return np.array(found) if found else np.zeros((0, 2))


def angle_check(
    robot_xy: np.ndarray, direction_xy: np.ndarray, points: np.ndarray, threshold: float
) -> np.ndarray:
    """Mask of ``points`` (k, 2) whose bearing from the robot is within ``threshold`` rad of
    ``direction_xy`` (2,) (step 2)."""
    d = points - robot_xy
    nd = point_distances(d)  # = np.linalg.norm(d, axis=1), without its overhead
    nh = vector_length(np.asarray(direction_xy, dtype=float).ravel())  # = np.linalg.norm
    if nh < 1e-9:
        return np.ones(len(points), dtype=bool)
    cos = (d @ direction_xy) / np.maximum(nd * nh, 1e-12)
    cos = np.minimum(np.maximum(cos, -1.0), 1.0)  # = np.clip(cos, -1, 1)
    return np.arccos(cos) < threshold + 1e-12


#: Up to this many (rectangle, entry) pairs the crash check runs on floats, beyond on arrays.
SMALL_PAIRS = 64


def crash_density(obstacle: MapRow, robot_xy: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Obstacle density D_obs (k,) of each robot–wander-point rectangle (step 3).

    The rectangle spans the robot position and the point; its rows are the obstacle-map rows it
    overlaps; a row is crash susceptible when an obstacle-map entry lies in the rectangle there.
    """
    grid = obstacle.grid
    lo = np.minimum(points, robot_xy)
    hi = np.maximum(points, robot_xy)
    row = grid.index_one
    ys = zip(lo[:, 1].tolist(), hi[:, 1].tolist(), strict=True)
    rows = np.array([row(y1) - row(y0) + 1 for y0, y1 in ys])  # rows the rectangle overlaps
    _, pos, cells = obstacle.live()
    if len(pos) == 0:
        return np.zeros(len(points))
    entry_row = cells % grid.cells  # the j of each entry's cell
    if len(pos) * len(points) <= SMALL_PAIRS:
        return np.array(_rows_hit_small(lo, hi, pos, entry_row)) / rows
    x, y = pos[:, 0], pos[:, 1]
    inside = (x >= lo[:, :1]) & (x <= hi[:, :1]) & (y >= lo[:, 1:]) & (y <= hi[:, 1:])  # (k, n)
    hits = np.zeros((len(points), grid.cells), dtype=bool)
    k, n = np.nonzero(inside)
    hits[k, entry_row[n]] = True
    return hits.sum(axis=1) / rows


def _rows_hit_small(
    lo: np.ndarray, hi: np.ndarray, pos: np.ndarray, entry_row: np.ndarray
) -> list[int]:
    """Per rectangle [lo, hi] (k, 2) m: how many distinct rows ``entry_row`` (n,) hold an entry
    ``pos`` (n, ≥2) m inside it (the same comparisons as the array path, on floats)."""
    entries = list(zip(pos[:, 0].tolist(), pos[:, 1].tolist(), entry_row.tolist(), strict=True))
    return [
        len({r for x, y, r in entries if x0 <= x <= x1 and y0 <= y <= y1})
        for (x0, y0), (x1, y1) in zip(lo.tolist(), hi.tolist(), strict=True)
    ]


def next_wander_point(
    maps: RobotMaps,
    robot_xy: np.ndarray,
    direction_xy: np.ndarray,
    rng: np.random.Generator,
    cfg: BehaviorsConfig,
    angle_threshold: float,
) -> tuple[np.ndarray | None, dict[str, float]]:
    """Steps 1-4 in the robot's ``maps`` from the robot at ``robot_xy`` (2,) m heading along
    ``direction_xy`` (2,), with ``cfg``'s ``adaptive_*`` settings and the angle threshold
    ``angle_threshold`` rad: the next wander point (2,) m or None, and the candidate counts
    per step (``free`` cells, ``candidates`` left after both checks)."""
    target = maps.target if cfg.adaptive_use_target_map else None
    free = free_cells(
        maps.coverage,
        maps.obstacle,
        robot_xy,
        cfg.adaptive_min_depth,
        cfg.adaptive_max_depth,
        cfg.adaptive_enough_cells,
        target,
    )
    passed = free[angle_check(robot_xy, direction_xy, free, angle_threshold)] if len(free) else free
    if len(passed):
        passed = passed[
            crash_density(maps.obstacle, robot_xy, passed) <= cfg.adaptive_row_density + 1e-12
        ]
    info = {"free": float(len(free)), "candidates": float(len(passed))}
    if len(passed) == 0:
        return None, info
    return passed[int(rng.integers(len(passed)))], info
