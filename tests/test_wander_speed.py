"""The fast paths of the wander maps and behaviors give the same bits as the plain array
algorithms they replace (§3.2.3.4, §3.2.3.5)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from controllers.behaviors import adaptive_wander
from controllers.behaviors.adaptive_wander import (
    angle_check,
    crash_density,
    free_cells,
    ring_offsets,
)
from controllers.behaviors.base import Stimulus
from controllers.behaviors.heuristic_wander import heuristic_wander, tangent_unit
from controllers.fields import FieldParams
from controllers.maps import GridSpec, SwarmGridMap, SwarmMaps, obstacle_grid
from mjswarm.scenario import MapsConfig
from mjswarm.types import Perception


def _points(rng: np.random.Generator, k: int, size: float) -> np.ndarray:
    """k random points (k, 3) m: clustered, on cell edges or spread past the region."""
    kind = rng.integers(3)
    if kind == 0:
        xy = rng.uniform(-5.0, size + 5.0, 2) + rng.normal(0.0, 3.0, (k, 2))
    elif kind == 1:
        xy = rng.integers(-1, 15, (k, 2)) * 8.0
    else:
        xy = rng.uniform(-20.0, size + 20.0, (k, 2))
    return np.concatenate([xy, rng.normal(0.0, 1.0, (k, 1))], axis=1)


def _mean_per_cell_reference(grid: GridSpec, pos: np.ndarray) -> np.ndarray:
    """Per-cell means (c, 3) in increasing cell order, with numpy's add.at sums."""
    uniq, inv = np.unique(grid.flat(pos[:, :2]), return_inverse=True)
    sums = np.zeros((len(uniq), 3))
    np.add.at(sums, inv, pos)
    return sums / np.bincount(inv)[:, None]


def test_each_robots_obstacle_entries_are_the_means_of_its_own_points_per_cell():
    rng = np.random.default_rng(3)
    for _ in range(100):
        m = SwarmGridMap(obstacle_grid(100.0, 5.0), 600.0, robots=4)
        per_robot = [_points(rng, int(rng.integers(0, 25)), 100.0) for _ in range(4)]
        who = np.repeat(np.arange(4), [len(p) for p in per_robot])
        m.add_per_cell(1.0, who, np.concatenate(per_robot))
        for robot, pos in enumerate(per_robot):
            got = m.live(robot).positions
            want = _mean_per_cell_reference(m.grid, pos) if len(pos) else np.zeros((0, 3))
            assert got.tobytes() == want.tobytes()
            assert m.counts[robot].sum() == len(want)


def test_the_buffer_and_the_counts_agree_robot_by_robot_through_adds_and_expiry():
    rng = np.random.default_rng(4)
    m = SwarmGridMap(GridSpec(100.0, 16.0), timeout=3.0, robots=3, capacity=2)
    for k in range(400):
        t = 0.25 * k
        per_robot = [_points(rng, int(rng.integers(0, 4)), 100.0) for _ in range(3)]
        who = np.repeat(np.arange(3), [len(p) for p in per_robot])
        pos = np.concatenate(per_robot)
        if k % 3:
            m.add(t, who, pos)
        else:
            m.add_per_cell(t, who, pos)
        m.expire(t)
        for robot in range(3):
            times, _, cells = m.live(robot)
            assert np.all(t - times <= 3.0)
            counts = np.bincount(cells, minlength=m.counts[robot].size)
            np.testing.assert_array_equal(counts, m.counts[robot].reshape(-1))
            occupied = np.count_nonzero(m.counts[robot]) / m.counts[robot].size
            assert m.row(robot).fraction_occupied() == occupied


def _free_cells_reference(coverage, obstacle, robot_xy, min_depth, max_depth, enough):
    """The expanding-ring search on arrays, ring by ring."""
    grid = coverage.grid
    m = grid.cells
    ij0 = grid.ij(robot_xy)
    found, total = [], 0
    for depth in range(1, max_depth + 1):
        ij = ij0 + ring_offsets(depth)
        inside = np.all((ij >= 0) & (ij < m), axis=1)
        if not inside.any():
            break
        ij = ij[inside]
        free = coverage.counts[ij[:, 0], ij[:, 1]] == 0
        centres = grid.center(ij)
        oij = obstacle.grid.ij(centres)
        free &= obstacle.counts[oij[:, 0], oij[:, 1]] == 0
        if free.any():
            found.append(centres[free])
            total += int(free.sum())
        if depth >= min_depth and total >= enough:
            break
    return np.concatenate(found) if found else np.zeros((0, 2))


def _crash_density_reference(obstacle, robot_xy, points):
    """D_obs on arrays: a (k, n, 2) rectangle test and a (k, rows) hit table."""
    grid = obstacle.grid
    lo, hi = np.minimum(points, robot_xy), np.maximum(points, robot_xy)
    rows = grid.ij(hi)[:, 1] - grid.ij(lo)[:, 1] + 1
    pos = obstacle.live().positions
    if len(pos) == 0:
        return np.zeros(len(points))
    xy = pos[:, :2]
    inside = np.all((xy[None] >= lo[:, None]) & (xy[None] <= hi[:, None]), axis=2)
    hits = np.zeros((len(points), grid.cells), dtype=bool)
    k, n = np.nonzero(inside)
    hits[k, grid.ij(xy)[n, 1]] = True
    return hits.sum(axis=1) / rows


def _angle_check_reference(robot_xy, direction_xy, points, threshold):
    d = points - robot_xy
    nh = float(np.linalg.norm(direction_xy))
    if nh < 1e-9:
        return np.ones(len(points), dtype=bool)
    cos = (d @ direction_xy) / np.maximum(np.linalg.norm(d, axis=1) * nh, 1e-12)
    return np.arccos(np.clip(cos, -1.0, 1.0)) < threshold + 1e-12


@pytest.mark.parametrize("small_pairs", [0, 64, 10**9])  # array path, mixed, float path
def test_the_wander_point_search_matches_the_array_algorithm(monkeypatch, small_pairs):
    monkeypatch.setattr(adaptive_wander, "SMALL_PAIRS", small_pairs)
    rng = np.random.default_rng(5)
    searched = 0
    for _ in range(300):
        maps = SwarmMaps(100.0, psr=10.0, odsr=5.0, maps_cfg=MapsConfig(), robots=1).row(0)
        for i in range(int(rng.integers(0, 40))):
            p = _points(rng, int(rng.integers(1, 6)), 100.0)
            maps.coverage.map.add(0.5 * i, [0], p[:1])
            maps.obstacle.map.add_per_cell(0.5 * i, np.zeros(len(p), dtype=int), p)
        robot = rng.uniform(-5.0, 105.0, 2)
        args = (int(rng.integers(1, 3)), int(rng.integers(1, 9)), int(rng.integers(1, 12)))
        got = free_cells(maps.coverage, maps.obstacle, robot, *args)
        want = _free_cells_reference(maps.coverage, maps.obstacle, robot, *args)
        assert got.shape == want.shape and got.tobytes() == want.tobytes()
        if len(got):
            searched += 1
            heading = rng.normal(size=2)
            thr = float(rng.uniform(0.1, 3.2))
            assert np.array_equal(
                angle_check(robot, heading, got, thr),
                _angle_check_reference(robot, heading, got, thr),
            )
            d = crash_density(maps.obstacle, robot, got)
            assert d.tobytes() == _crash_density_reference(maps.obstacle, robot, got).tobytes()
    assert searched > 100


def _stimulus(t: float, normal: np.ndarray) -> Stimulus:
    heading = np.array([0.8, 0.6, 0.0])
    p = Perception(0, t, np.zeros(3), 0.0, heading, np.zeros(3), normal, 0, True)
    return Stimulus(p)


def test_heuristic_wander_keeps_its_pull_until_the_direction_or_normal_changes():
    hw = heuristic_wander(FieldParams(40.0), np.random.default_rng(0), 1.0, 0.1, dwell=10.0)
    up = np.array([0.0, 0.0, 1.0])
    first = hw.respond(_stimulus(0.0, up))
    kept = first.force.tobytes()
    again = hw.respond(_stimulus(0.1, up.copy()))
    assert again.force.tobytes() == kept and not first.force.flags.writeable
    assert again.info == {"age": pytest.approx(0.1)}
    tilted = np.array([0.0, math.sin(0.2), math.cos(0.2)])
    out = hw.respond(_stimulus(0.2, tilted))
    want = 40.0 * tangent_unit(hw.direction, tilted)
    assert out.force.tobytes() == want.tobytes() and out.triggered
    assert first.force.tobytes() == kept  # a force handed out earlier never changes
    renewed = hw.respond(_stimulus(10.5, tilted))  # past the dwell: a new direction
    assert renewed.force.tobytes() != out.force.tobytes()
    assert renewed.force.tobytes() == (40.0 * tangent_unit(hw.direction, tilted)).tobytes()
