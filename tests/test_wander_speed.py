"""The wander maps' obstacle means and ring buffers, and heuristic wander's kept pull
(§3.2.3.4, §3.2.3.5)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from controllers.behaviors.base import Stimulus
from controllers.behaviors.heuristic_wander import heuristic_wander, tangent_unit
from controllers.fields import FieldParams
from controllers.maps import GridSpec, SwarmGridMap, obstacle_grid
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
    assert again.force.tobytes() == kept
    assert again.info == {"age": pytest.approx(0.1)}
    tilted = np.array([0.0, math.sin(0.2), math.cos(0.2)])
    out = hw.respond(_stimulus(0.2, tilted))
    want = 40.0 * tangent_unit(hw.direction, tilted)
    assert out.force.tobytes() == want.tobytes() and out.triggered
    assert first.force.tobytes() == kept  # a force handed out earlier never changes
    renewed = hw.respond(_stimulus(10.5, tilted))  # past the dwell: a new direction
    assert renewed.force.tobytes() != out.force.tobytes()
    assert renewed.force.tobytes() == (40.0 * tangent_unit(hw.direction, tilted)).tobytes()
