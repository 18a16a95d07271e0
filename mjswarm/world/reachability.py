"""Which places the robots can drive to: ground no steeper than they climb, off obstacles,
connected to where a robot stands (for reporting tasks no robot can reach).

The terrain's grid samples are *passable* when the slope there is at most the robot's climb
limit (deg, ``mjswarm.robot_limits``) and no obstacle or wall (grown by the robot's plan radius)
covers them; passable samples joined by 8-neighbour steps form connected areas (scipy's
``ndimage.label``). A point is *reachable* when a passable sample within ``radius`` m of it
lies in an area that holds a robot.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from scipy import ndimage

from mjswarm.world import obstacles as obstacle_lib
from mjswarm.world.terrain import Terrain


def reachable_grid(
    terrain: Terrain,
    limit_deg: float,
    prims: Sequence,
    robots_xy: np.ndarray,
    robot_radius: float,
) -> np.ndarray:
    """(nrow, ncol) bool over the terrain's grid samples: passable and connected to a robot
    at ``robots_xy`` (n, 2) m (see the module doc)."""
    nrow, ncol = terrain.heights.shape
    x0, y0, x1, y1 = terrain.region
    gx, gy = np.meshgrid(np.linspace(x0, x1, ncol), np.linspace(y0, y1, nrow))
    passable = np.degrees(np.asarray(terrain.slope(gx, gy))) <= limit_deg
    passable &= ~_blocked(terrain, prims, robot_radius)
    labels, _ = ndimage.label(passable, structure=np.ones((3, 3), dtype=int))
    xy = np.asarray(robots_xy, dtype=float).reshape(-1, 2)
    j = np.clip(np.rint((xy[:, 0] - x0) / terrain.dx).astype(int), 0, ncol - 1)
    i = np.clip(np.rint((xy[:, 1] - y0) / terrain.dy).astype(int), 0, nrow - 1)
    seeds = np.unique(labels[i, j])
    seeds = seeds[seeds > 0]
    return np.isin(labels, seeds)


def _blocked(terrain: Terrain, prims: Sequence, margin: float) -> np.ndarray:
    """(nrow, ncol) bool: grid samples inside an obstacle grown by ``margin`` m, each
    primitive tested only on the samples of its bounding box."""
    nrow, ncol = terrain.heights.shape
    x0, y0 = terrain.region[0], terrain.region[1]
    out = np.zeros((nrow, ncol), dtype=bool)
    for p in prims:
        ex, ey = p.extent
        j0 = max(0, int(np.floor((p.center[0] - ex - margin - x0) / terrain.dx)))
        j1 = min(ncol - 1, int(np.ceil((p.center[0] + ex + margin - x0) / terrain.dx)))
        i0 = max(0, int(np.floor((p.center[1] - ey - margin - y0) / terrain.dy)))
        i1 = min(nrow - 1, int(np.ceil((p.center[1] + ey + margin - y0) / terrain.dy)))
        if j1 < j0 or i1 < i0:
            continue
        gx, gy = np.meshgrid(
            x0 + terrain.dx * np.arange(j0, j1 + 1), y0 + terrain.dy * np.arange(i0, i1 + 1)
        )
        inside = obstacle_lib.occupied([p], np.column_stack([gx.ravel(), gy.ravel()]), margin)
        out[i0 : i1 + 1, j0 : j1 + 1] |= inside.reshape(gx.shape)
    return out


def reachable_points(
    terrain: Terrain, reachable: np.ndarray, points: np.ndarray, radius: float
) -> np.ndarray:
    """(k,) bool: whether a reachable grid sample lies within ``radius`` m of each point
    (k, 2) m."""
    pts = np.asarray(points, dtype=float).reshape(-1, 2)
    if len(pts) == 0:
        return np.zeros(0, dtype=bool)
    nrow, ncol = reachable.shape
    x0, y0 = terrain.region[0], terrain.region[1]
    out = np.zeros(len(pts), dtype=bool)
    for k, (x, y) in enumerate(pts):
        j0 = max(0, int(np.floor((x - radius - x0) / terrain.dx)))
        j1 = min(ncol - 1, int(np.ceil((x + radius - x0) / terrain.dx)))
        i0 = max(0, int(np.floor((y - radius - y0) / terrain.dy)))
        i1 = min(nrow - 1, int(np.ceil((y + radius - y0) / terrain.dy)))
        if j1 < j0 or i1 < i0:
            continue
        sub = reachable[i0 : i1 + 1, j0 : j1 + 1]
        sx = x0 + terrain.dx * np.arange(j0, j1 + 1)
        sy = y0 + terrain.dy * np.arange(i0, i1 + 1)
        near = (sx[None, :] - x) ** 2 + (sy[:, None] - y) ** 2 <= radius * radius
        out[k] = bool((sub & near).any())
    return out
