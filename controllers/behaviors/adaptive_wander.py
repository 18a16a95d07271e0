"""Adaptive wander behavior (thesis §3.2.2.5, §3.2.3.5.2): fuse the time-varying maps into the
next wander point and pull towards it with the constant Table 1 magnitude (F1 = 40).

Next wander point (the algorithm "Adaptive Next Wander Direction Generation", no target map):

1. free cells: expanding-ring search of the coverage map around the robot's cell (depth 1, 2, …,
   Fig 26; rings are clipped at the region boundary) for cells with no entry whose obstacle-map
   cell (the one holding the cell centre) is also empty, until ``enough`` were found at a depth
   ≥ ``min_depth`` or ``max_depth`` is searched; the candidates are the cell centres;
2. angle check: keep candidates within α_w_thr of the robot's current direction (Fig 31);
3. obstacle crash check: in the robot–wander-point rectangle (RWPR, Fig 29) count the
   obstacle-map rows holding an obstacle entry inside the rectangle; drop the candidate when
   susceptible rows / rows exceeds the threshold (Fig 30);
4. pick one of the rest uniformly at random;
5. go there for t_est = |P_r − P_wp| / E{v_r}, or until within ``arrive`` m of it, then repeat.

When no candidate survives the behavior is not triggered for now (heuristic wander takes over,
Evaluator 3); it searches again after ``retry`` s (the maps only change at their updates).
"""

from __future__ import annotations

import functools
import math

import numpy as np

from controllers.behaviors.base import Behavior, BehaviorOutput, Stimulus
from controllers.fields import FieldParams, vector_length
from controllers.maps import TimedGridMap, WanderMaps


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


def free_cells(
    coverage: TimedGridMap,
    obstacle: TimedGridMap,
    robot_xy: np.ndarray,
    min_depth: int,
    max_depth: int,
    enough: int,
    target: TimedGridMap | None = None,
) -> np.ndarray:
    """Centres (k, 2) m of free cells found by the expanding-ring search (step 1)."""
    grid = coverage.grid
    m = grid.cells
    ij0 = grid.ij(robot_xy)
    found: list[np.ndarray] = []
    total = 0
    for depth in range(1, max_depth + 1):
        ij = ij0 + ring_offsets(depth)
        inside = np.all((ij >= 0) & (ij < m), axis=1)
        if not inside.any():
            break  # the whole grid has been searched
        ij = ij[inside]
        free = coverage.counts[ij[:, 0], ij[:, 1]] == 0
        centres = grid.center(ij)
        oij = obstacle.grid.ij(centres)
        free &= obstacle.counts[oij[:, 0], oij[:, 1]] == 0
        if target is not None:
            free &= target.counts[ij[:, 0], ij[:, 1]] == 0
        if free.any():
            found.append(centres[free])
            total += int(free.sum())
        if depth >= min_depth and total >= enough:
            break
    return np.concatenate(found) if found else np.zeros((0, 2))


def angle_check(
    robot_xy: np.ndarray, direction_xy: np.ndarray, points: np.ndarray, threshold: float
) -> np.ndarray:
    """Mask of ``points`` (k, 2) whose bearing from the robot is within ``threshold`` rad of
    ``direction_xy`` (2,) (step 2)."""
    d = points - robot_xy
    nd = np.linalg.norm(d, axis=1)
    nh = float(np.linalg.norm(direction_xy))
    if nh < 1e-9:
        return np.ones(len(points), dtype=bool)
    cos = (d @ direction_xy) / np.maximum(nd * nh, 1e-12)
    return np.arccos(np.clip(cos, -1.0, 1.0)) < threshold + 1e-12


def crash_density(obstacle: TimedGridMap, robot_xy: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Obstacle density D_obs (k,) of each robot–wander-point rectangle (step 3).

    The rectangle spans the robot position and the point; its rows are the obstacle-map rows it
    overlaps; a row is crash susceptible when an obstacle-map entry lies in the rectangle there.
    """
    grid = obstacle.grid
    lo = np.minimum(points, robot_xy)
    hi = np.maximum(points, robot_xy)
    r0 = grid.ij(lo)[:, 1]
    r1 = grid.ij(hi)[:, 1]
    rows = r1 - r0 + 1
    _, pos = obstacle.live()
    if len(pos) == 0:
        return np.zeros(len(points))
    xy = pos[:, :2]
    inside = np.all((xy[None, :, :] >= lo[:, None, :]) & (xy[None, :, :] <= hi[:, None, :]), axis=2)
    entry_row = grid.ij(xy)[:, 1]
    hits = np.zeros((len(points), grid.cells), dtype=bool)
    k, n = np.nonzero(inside)
    hits[k, entry_row[n]] = True
    return hits.sum(axis=1) / rows


def next_wander_point(
    maps: WanderMaps,
    robot_xy: np.ndarray,
    direction_xy: np.ndarray,
    rng: np.random.Generator,
    cfg,
    angle_threshold: float,
) -> tuple[np.ndarray | None, dict[str, float]]:
    """Steps 1-4: the next wander point (2,) m or None, and the candidate counts per step."""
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


class AdaptiveWander(Behavior):
    """Map-fusing wander towards a chosen wander point (step 5 holds it for t_est).

    ``cfg`` is the scenario's ``BehaviorsConfig``; ``retry`` s between failed searches.
    """

    name = "adaptive_wander"

    def __init__(
        self, params: FieldParams, maps: WanderMaps, rng: np.random.Generator, cfg, retry: float
    ) -> None:
        self.params = params
        self.maps = maps
        self.rng = rng
        self.cfg = cfg
        self.angle = math.radians(cfg.adaptive_angle_threshold)
        self.retry = retry
        self.reset()

    def reset(self) -> None:
        self.point: np.ndarray | None = None
        self.since = -math.inf
        self.t_est = 0.0
        self.next_search = -math.inf
        self.last_info: dict[str, float] = {}

    def respond(self, stimulus: Stimulus) -> BehaviorOutput:
        p = stimulus.perception
        xy = p.position[:2]
        if self.point is not None:
            done = (
                p.time - self.since >= self.t_est
                or vector_length(self.point - xy) < self.cfg.adaptive_arrive_distance
            )
            if done:
                self.point = None
        if self.point is None and p.time >= self.next_search - 1e-9:
            point, self.last_info = next_wander_point(
                self.maps, xy, p.heading[:2], self.rng, self.cfg, self.angle
            )
            if point is None:
                self.next_search = p.time + self.retry
            else:
                self.point = point
                self.since = p.time
                self.t_est = vector_length(point - xy) / max(stimulus.mean_speed, 1e-6)
        if self.point is None:
            return BehaviorOutput(info=dict(self.last_info))
        d = self.point - xy
        dist = vector_length(d)
        mag = self.params.at(dist)
        s = mag / max(dist, 1e-9)
        dx, dy = d.tolist()
        force = np.array([dx * s, dy * s, 0.0 * s])  # (d, 0) · s
        info = {**self.last_info, "distance": dist, "t_est": self.t_est}
        return BehaviorOutput(force, mag > 0.0, info)
