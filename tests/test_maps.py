"""Time-varying maps, adaptive wander point selection and the coverage metric (§3.2.3.5, §6.2)."""

from __future__ import annotations

import math
import time

import numpy as np
import pytest

from controllers.behaviors.wander_point import (
    angle_check,
    crash_density,
    free_cells,
    next_wander_point,
    ring_offsets,
)
from controllers.coverage import CoverageMeter, time_to_coverage
from controllers.maps import (
    MAP_NAMES,
    GridSpec,
    MapRow,
    RobotMaps,
    SwarmGridMap,
    SwarmMaps,
    coverage_grid,
    obstacle_grid,
)
from mjswarm.perceptions import Perceptions
from mjswarm.scenario import BehaviorsConfig, MapsConfig
from mjswarm.types import Perception


def test_map_cells_are_two_rho_times_the_sensor_range():
    cov = coverage_grid(100.0, psr=10.0)
    assert cov.cell == pytest.approx(16.0) and cov.cells == 7 and cov.count == 49
    obs = obstacle_grid(100.0, odsr=5.0)
    assert obs.cell == pytest.approx(8.0) and obs.cells == 13
    assert GridSpec(96.0, 16.0).cells == 6
    np.testing.assert_array_equal(
        cov.ij(np.array([[0.0, 15.9], [16.0, 99.9], [-3.0, 150.0]])), [[0, 0], [1, 6], [0, 6]]
    )


def test_timeouts_default_to_the_thesis_ratios():
    cfg = MapsConfig()
    assert (cfg.coverage_timeout, cfg.to_obs, cfg.to_tar) == (400.0, 600.0, 100.0)
    assert MapsConfig(coverage_timeout=200.0, obstacle_timeout=300.0).to_obs == 300.0


def _row(robot: int, x: float, y: float = 5.0) -> tuple[list[int], np.ndarray]:
    return [robot], np.array([[x, y, 0.0]])


def test_entries_expire_exactly_when_older_than_the_timeout():
    m = SwarmGridMap(coverage_grid(100.0, 10.0), timeout=400.0, robots=2)
    m.add(0.1, [0], np.array([[5.0, 5.0, 0.0]]))
    m.add(0.3, [0, 0, 1], np.array([[5.0, 5.0, 0.0], [50.0, 50.0, 0.0], [5.0, 5.0, 0.0]]))
    assert m.counts[0, 0, 0] == 2 and m.counts[0, 3, 3] == 1 and m.counts[1, 0, 0] == 1
    assert m.expire(400.1) == 0  # T_curr − T1 = TO exactly: kept
    assert m.counts[0, 0, 0] == 2
    assert m.expire(np.nextafter(400.1, 1e9)) == 1  # just past: deleted
    assert m.counts[0, 0, 0] == 1 and m.entries(0) == 2 and m.entries(1) == 1
    assert m.expire(400.3) == 0
    assert m.expire(400.31) == 3  # every robot's entries of 0.3 s
    assert m.entries(0) == m.entries(1) == 0 and not m.counts.any()


def test_entries_must_come_in_time_order_and_robot_by_robot():
    m = SwarmGridMap(coverage_grid(100.0, 10.0), timeout=10.0, robots=3)
    m.add(1.0, [0, 2], np.zeros((2, 3)))
    m.add(1.0, [1], np.zeros((1, 3)))  # the same time again is fine
    with pytest.raises(ValueError, match="time order"):
        m.add(0.5, [0], np.zeros((1, 3)))
    with pytest.raises(ValueError, match="robot by robot"):
        m.add(2.0, [2, 0], np.zeros((2, 3)))
    with pytest.raises(ValueError, match="out of range"):
        m.add(2.0, [3], np.zeros((1, 3)))


def test_a_robots_entries_only_count_in_its_own_row():
    m = SwarmGridMap(coverage_grid(100.0, 10.0), timeout=10.0, robots=3)
    m.add(0.0, *_row(1, 20.0))
    m.add(1.0, [0, 1], np.array([[90.0, 90.0, 0.0], [20.0, 40.0, 0.0]]))
    assert not m.counts[2].any()
    assert m.counts[0, 5, 5] == 1 and m.counts[0].sum() == 1
    assert m.counts[1, 1, 0] == 1 and m.counts[1, 1, 2] == 1 and m.counts[1].sum() == 2
    times, pos, cells = m.live(1)
    np.testing.assert_array_equal(times, [0.0, 1.0])
    np.testing.assert_array_equal(pos[:, :2], [[20.0, 5.0], [20.0, 40.0]])
    np.testing.assert_array_equal(cells, [1 * 7 + 0, 1 * 7 + 2])
    assert len(m.live(2).times) == 0
    row = m.row(1)
    assert row.counts.base is not None and row.fraction_occupied() == pytest.approx(2 / 49)
    m.expire(10.5)  # robot 1's entry of 0 s is gone, robot 0's of 1 s is not
    assert row.entries == 1 and m.row(0).entries == 1


def test_memory_is_reported_per_robot_in_entries_and_bytes():
    cfg = MapsConfig(coverage_timeout=10.0)
    maps = SwarmMaps(100.0, psr=10.0, odsr=5.0, maps_cfg=cfg, robots=2)
    m = maps.coverage
    for k in range(50):
        m.add(float(k), [0, 1] if k % 2 else [0], np.array([[k * 2.0, 1.0, 0.0]] * (1 + k % 2)))
    assert m.row(0).entries == 50 and m.row(0).memory_bytes == 50 * MapRow.ENTRY_BYTES
    assert maps.row(1).memory()["coverage"] == (25, 25 * 32)
    m.expire(49.0)  # keeps entries with time ≥ 39
    assert m.row(0).entries == 11 and m.row(1).entries == 6  # odd times 39-49
    np.testing.assert_array_equal(m.live(0).times, np.arange(39.0, 50.0))
    assert maps.row(0).memory()["obstacle"] == (0, 0)


def test_steady_state_memory_is_proportional_to_the_timeout():
    # Fig 25: steady-state memory of TO = 3000 s is 1.5× that of 2000 s and 3× that of 1000 s
    entries = {}
    for to in (1000.0, 2000.0, 3000.0):
        m = SwarmGridMap(coverage_grid(100.0, 10.0), to, robots=1)
        for k in range(8000):
            m.add(float(k), *_row(0, 50.0))
            m.expire(float(k))
        entries[to] = m.entries(0)
    assert entries[3000.0] / entries[2000.0] == pytest.approx(1.5, rel=1e-3)
    assert entries[3000.0] / entries[1000.0] == pytest.approx(3.0, rel=1e-3)


def test_obstacle_map_takes_one_entry_per_touched_cell_per_robot():
    m = SwarmGridMap(obstacle_grid(100.0, 5.0), 600.0, robots=2)
    pts = np.array([[1.0, 1.0, 0.0], [3.0, 1.0, 0.0], [9.0, 1.0, 0.0], [1.0, 1.0, 0.0]])
    m.add_per_cell(2.0, [0, 0, 0, 1], pts)
    assert m.entries(0) == 2 and m.counts[0, 0, 0] == 1 and m.counts[0, 1, 0] == 1
    assert m.entries(1) == 1 and m.counts[1, 0, 0] == 1
    np.testing.assert_allclose(sorted(m.live(0).positions[:, 0]), [2.0, 9.0])
    np.testing.assert_allclose(m.live(1).positions, [[1.0, 1.0, 0.0]])


def _perception(t: float, xy, obstacles=()) -> Perception:
    return Perception(
        0,
        t,
        np.array([xy[0], xy[1], 0.0]),
        0.0,
        np.array([1.0, 0.0, 0.0]),
        np.zeros(3),
        np.array([0.0, 0.0, 1.0]),
        0,
        True,
        obstacle_points=np.array(obstacles, dtype=float).reshape(-1, 3),
    )


def test_one_robot_alone_keeps_the_maps_it_keeps_in_a_swarm():
    rng = np.random.default_rng(1)
    swarm = SwarmMaps(
        100.0, psr=10.0, odsr=5.0, maps_cfg=MapsConfig(coverage_timeout=20.0), robots=3
    )
    alone = SwarmMaps(
        100.0, psr=10.0, odsr=5.0, maps_cfg=MapsConfig(coverage_timeout=20.0), robots=1
    )
    for k in range(400):  # 40 s at 10 Hz
        ps = [
            _perception(
                0.1 * k, rng.uniform(0, 100, 2), rng.uniform(0, 100, (int(rng.integers(4)), 3))
            )
            for _ in range(3)
        ]
        swarm.update(Perceptions.of(ps), np.arange(3), np.arange(3))
        alone.row(0).update(ps[1])
    for name in MAP_NAMES:
        mine, lone = swarm.row(1).all()[name], alone.row(0).all()[name]
        np.testing.assert_array_equal(mine.counts, lone.counts)
        for a, b in zip(mine.live(), lone.live(), strict=True):
            assert a.tobytes() == b.tobytes()
    assert swarm.row(1).memory() == alone.row(0).memory()
    assert swarm.row(1).memory()["coverage"][0] == 40  # 20 s of entries every 0.5 s (+ t = 0)


def test_a_full_map_costs_no_more_per_update_than_an_empty_one():
    def per_tick(prefill: int) -> float:
        m = SwarmGridMap(coverage_grid(100.0, 10.0), timeout=1e9, robots=1)
        rows = np.stack([np.arange(1000) % 100, np.full(1000, 7.0), np.zeros(1000)], axis=1)
        for k in range(prefill // 1000):
            m.add(float(k), np.zeros(1000, dtype=int), rows)
        t0 = prefill
        best = math.inf
        for rep in range(5):
            start = time.perf_counter()
            for k in range(300):
                now = float(t0 + rep * 300 + k)
                m.add(now, *_row(0, 3.0, 3.0))
                m.expire(now)
            best = min(best, time.perf_counter() - start)
        return best

    assert per_tick(200_000) < 3.0 * per_tick(0)


# --- adaptive wander fusion (§3.2.3.5.2) ----------------------------------------------------


def _maps(size=100.0) -> RobotMaps:
    return SwarmMaps(size, psr=10.0, odsr=5.0, maps_cfg=MapsConfig(), robots=1).row(0)


def _seen(row: MapRow, time: float, xy) -> None:
    """An entry at ``xy`` m in the robot's map ``row`` at ``time`` s."""
    row.map.add(time, [row.robot], np.array([[xy[0], xy[1], 0.0]]))


def test_search_rings_are_squares_of_eight_times_depth_cells():
    for d in (1, 2, 5):
        off = ring_offsets(d)
        assert len(off) == 8 * d and len({tuple(o) for o in off}) == 8 * d
        assert np.all(np.abs(off).max(axis=1) == d)


def test_ring_search_finds_the_free_cells_nearest_first_and_skips_obstacle_cells():
    maps = _maps()
    cov = maps.coverage
    cov.counts[:] = 1  # everything visited …
    cov.counts[5, 3] = 0  # … except a depth-2 cell
    cov.counts[3, 6] = 0  # … and a depth-3 cell
    robot = np.array([56.0, 56.0])  # cell (3, 3)
    found = free_cells(cov, maps.obstacle, robot, min_depth=1, max_depth=6, enough=1)
    np.testing.assert_allclose(found, [[88.0, 56.0]])  # stops at depth 2 with enough cells
    both = free_cells(cov, maps.obstacle, robot, 1, 6, enough=2)
    assert len(both) == 2
    # an obstacle seen in the depth-2 cell's centre makes it not free
    _seen(maps.obstacle, 0.0, (88.0, 56.0))
    found = free_cells(cov, maps.obstacle, robot, 1, 6, enough=1)
    np.testing.assert_allclose(
        found, [[56.0, 98.0]]
    )  # centre of the edge cell's part in the region
    assert len(free_cells(cov, maps.obstacle, robot, 1, 1, enough=1)) == 0  # depth limit


def test_ring_search_is_clipped_at_the_region_boundary():
    maps = _maps()
    corner = free_cells(maps.coverage, maps.obstacle, np.array([1.0, 1.0]), 1, 1, 1)
    assert len(corner) == 3  # the depth-1 ring of a corner cell has 3 cells in the grid


def test_angle_check_keeps_points_within_the_threshold():
    pts = np.array([[10.0, 0.0], [10.0, 10.0], [0.0, 10.0], [-10.0, 1.0]])
    keep = angle_check(np.zeros(2), np.array([1.0, 0.0]), pts, math.radians(50))
    np.testing.assert_array_equal(keep, [True, True, False, False])


def test_crash_density_counts_obstacle_rows_of_the_robot_wander_point_rectangle():
    # Fig 30: 7 rows, 4 of them holding obstacles → 0.57
    maps = _maps()
    obs = maps.obstacle  # 8 m cells
    robot = np.array([4.0, 4.0])  # row 0
    wp = np.array([60.0, 52.0])  # row 6 → 7 rows
    for row in (1, 2, 4, 5):
        _seen(obs, 0.0, (30.0, 8.0 * row + 4.0))
    _seen(obs, 0.0, (90.0, 20.0))  # outside the rectangle: ignored
    d = crash_density(obs, robot, np.array([wp, [60.0, 4.0]]))
    assert d[0] == pytest.approx(4 / 7) and d[1] == 0.0


def _cfg(**kw) -> BehaviorsConfig:
    return BehaviorsConfig(**kw)


def test_wander_point_is_a_random_pick_among_the_points_that_pass_both_checks():
    maps = _maps()
    maps.coverage.counts[:] = 1
    for ij in ((4, 3), (2, 3), (4, 5)):  # ahead (+x), behind, ahead but walled
        maps.coverage.counts[ij] = 0
    robot = np.array([56.0, 56.0])  # cell (3, 3), heading +x
    for y in np.arange(64.0, 100.0, 8.0):  # a wall of obstacle entries between robot and (4, 5)
        _seen(maps.obstacle, 0.0, (64.5, y))
    cfg = _cfg(adaptive_enough_cells=10, adaptive_max_depth=3, adaptive_row_density=0.5)
    rng = np.random.default_rng(0)
    picks = {
        tuple(
            np.round(
                next_wander_point(maps, robot, np.array([1.0, 0.0]), rng, cfg, math.radians(90))[0]
            )
        )
        for _ in range(20)
    }
    assert picks == {(72.0, 56.0)}
    # with a looser density threshold both ahead points are picked, uniformly
    cfg2 = _cfg(adaptive_enough_cells=10, adaptive_max_depth=3, adaptive_row_density=1.0)
    got = [
        tuple(next_wander_point(maps, robot, np.array([1.0, 0.0]), rng, cfg2, math.radians(90))[0])
        for _ in range(400)
    ]
    counts = {p: got.count(p) for p in set(got)}
    assert len(counts) == 2 and min(counts.values()) > 150
    # nothing passes when everything is visited → None (heuristic wander takes over)
    maps.coverage.counts[:] = 1
    point, info = next_wander_point(maps, robot, np.array([1.0, 0.0]), rng, cfg, math.radians(90))
    assert point is None and info["free"] == 0


# --- coverage metric (§6.2) -----------------------------------------------------------------


def test_coverage_is_covered_cells_over_all_cells_per_robot_and_team():
    meter = CoverageMeter(coverage_grid(100.0, 10.0), n_robots=2)
    meter.update(np.array([[1.0, 1.0], [1.0, 1.0]]))
    meter.update(np.array([[20.0, 1.0], [1.0, 20.0]]))
    meter.update(np.array([[21.0, 2.0], [90.0, 90.0]]))
    np.testing.assert_allclose(meter.robot(), [2 / 49, 3 / 49])
    assert meter.team() == pytest.approx(4 / 49)
    assert time_to_coverage([1, 2, 3, 4], [0.1, 0.5, 0.96, 1.0], 0.95) == 3
    assert time_to_coverage([1, 2], [0.1, 0.2], 0.95) == math.inf


def test_wander_maps_update_at_their_period_and_report_memory():
    maps = _maps()
    for k in range(30):  # 3 s at 10 Hz, update period 0.5 s → 6 updates
        due = maps.update(_perception(0.1 * k, (50.0, 50.0), [[51.0, 50.0, 0.0]]))
        assert due == (k % 5 == 0)
    mem = maps.memory()
    assert mem["coverage"] == (6, 6 * MapRow.ENTRY_BYTES)
    assert mem["obstacle"][0] == 6 and mem["target"] == (0, 0)
    assert maps.fitness_coverage.fraction_occupied() == pytest.approx(1 / 49)
