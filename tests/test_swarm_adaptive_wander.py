"""Adaptive wander (§3.2.3.5.2) of a whole swarm as arrays, one row per robot: each robot is
pulled towards a free cell of its own maps (the part of the region it has not visited, or not
since its entries expired), holds the point for t_est or until it arrives, retries a failed
search after ``retry`` s; rows are independent of who shares the pass, and one robot is a
swarm of n = 1."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from controllers.behaviors import wander_point
from controllers.behaviors.adaptive_wander import SwarmAdaptiveWander
from controllers.behaviors.base import Stimulus
from controllers.behaviors.wander_point import angle_check, crash_density, free_cells
from controllers.fields import FieldParams
from controllers.maps import RobotMaps, SwarmMaps
from mjswarm.bench import bench_scenario
from mjswarm.perceptions import Perceptions
from mjswarm.scenario import BehaviorsConfig, MapsConfig
from mjswarm.sim import Simulation
from mjswarm.types import Perception

SIZE, PSR, ODSR = 100.0, 10.0, 5.0  # coverage cells 16 m (7 × 7), obstacle cells 8 m
TO_COV = 100.0  # s
RETRY = 0.5  # s
ALL_CELLS = list(itertools.product(range(7), range(7)))


def swarm_maps(n: int) -> SwarmMaps:
    return SwarmMaps(SIZE, PSR, ODSR, MapsConfig(coverage_timeout=TO_COV), robots=n)


def wanders(maps: list[RobotMaps], seeds, **cfg) -> SwarmAdaptiveWander:
    config = BehaviorsConfig(**({"adaptive_angle_threshold": 180.0} | cfg))
    rngs = [np.random.default_rng(s) for s in seeds]
    return SwarmAdaptiveWander(FieldParams(40.0), maps, config, RETRY, rngs)


def perception(t: float, xy, heading=(1.0, 0.0)) -> Perception:
    h = np.array([heading[0], heading[1], 0.0])
    up = np.array([0.0, 0.0, 1.0])
    return Perception(0, t, np.array([xy[0], xy[1], 0.1]), 0.0, h, np.zeros(3), up, 0, True)


def at(t: float, xy, mean_speed: float = 1.0) -> Stimulus:
    return Stimulus(perception(t, xy), mean_speed=mean_speed)


def visit(maps: RobotMaps, t: float, cells) -> None:
    """Coverage entries of the robot at time ``t`` s at the centres of coverage cells ``cells``."""
    grid = maps.coverage.grid
    pos = np.array([[*grid.center_one(i, j), 0.0] for i, j in cells])
    maps.coverage.map.add(t, np.full(len(pos), maps.robot), pos)


def test_the_pull_points_to_the_part_of_the_region_the_robot_has_not_visited():
    maps = swarm_maps(1).row(0)
    visit(maps, 0.0, [(i, j) for i, j in ALL_CELLS if i >= 2])  # all but the west strip
    aw = wanders([maps], [0]).row(0)
    robot = np.array([56.0, 56.0])  # cell (3, 3), heading east: the free cells lie behind it
    out = aw.respond(at(0.0, robot))
    assert out.triggered and np.linalg.norm(out.force) == pytest.approx(40.0)
    point = aw.point
    assert maps.coverage.grid.index_one(point[0]) < 2  # a cell of the west strip
    away = np.linalg.norm(point - robot)
    np.testing.assert_allclose(out.force[:2] / 40.0, (point - robot) / away, atol=1e-12)
    assert out.force[2] == 0.0 and out.info["distance"] == pytest.approx(away)
    assert out.info["free"] >= out.info["candidates"] >= 1


def test_once_old_visits_expire_the_robot_is_drawn_back_there():
    maps = swarm_maps(1).row(0)
    visit(maps, 0.0, [(i, j) for i, j in ALL_CELLS if j < 3])  # the south, long ago
    visit(maps, 60.0, [(i, j) for i, j in ALL_CELLS if j >= 3])  # the north, recently
    aw = wanders([maps], [1]).row(0)
    assert not aw.respond(at(60.0, (56.0, 56.0))).triggered  # all visited: heuristic wander's
    maps.coverage.map.expire(TO_COV + 1.0)  # the south's entries are older than TO_cov now
    out = aw.respond(at(TO_COV + 1.0, (56.0, 56.0)))
    assert out.triggered and maps.coverage.grid.index_one(aw.point[1]) < 3  # back south
    assert out.force[1] < 0.0


def test_a_failed_search_is_retried_only_after_the_retry_time():
    maps = swarm_maps(1).row(0)
    visit(maps, 0.0, ALL_CELLS)
    aw = wanders([maps], [2]).row(0)
    first = aw.respond(at(0.0, (56.0, 56.0)))
    assert not first.triggered and first.info == {"free": 0.0, "candidates": 0.0}
    maps.coverage.map.expire(TO_COV + 1.0)  # everything free again …
    assert not aw.respond(at(0.2, (56.0, 56.0))).triggered  # … but no search before 0.5 s
    assert aw.respond(at(RETRY, (56.0, 56.0))).triggered


def test_the_point_is_held_until_the_robot_arrives_or_t_est_is_over_and_reset_drops_it():
    maps = swarm_maps(1).row(0)
    aw = wanders([maps], [3], adaptive_arrive_distance=1.0).row(0)
    robot = np.array([56.0, 56.0])
    aw.respond(at(0.0, robot, mean_speed=2.0))
    point = aw.point
    t_est = np.linalg.norm(point - robot) / 2.0
    assert aw.t_est == pytest.approx(t_est)
    aw.respond(at(t_est - 0.1, robot + 0.5 * (point - robot)))  # on its way, not there yet
    np.testing.assert_array_equal(aw.point, point)
    aw.respond(at(t_est - 0.05, point + 0.5))  # within 1 m of it: arrived, a new point
    assert aw.point is not None and not np.array_equal(aw.point, point)
    aw.reset()
    assert aw.point is None
    out = aw.respond(at(t_est, robot))  # afresh: a new search at once
    assert out.triggered and aw.point is not None


def test_each_row_is_what_its_robot_gets_alone_bit_for_bit():
    n, ticks = 5, 600
    rng = np.random.default_rng(7)
    shared = swarm_maps(n)
    together = wanders([shared.row(i) for i in range(n)], range(30, 30 + n))
    alone_maps = [swarm_maps(1) for _ in range(n)]
    alone = [wanders([alone_maps[i].row(0)], [30 + i]) for i in range(n)]
    xy = rng.uniform(10.0, 90.0, (n, 2))
    held = searched = 0
    for k in range(ticks):
        t = 0.1 * k
        yaw = rng.uniform(-np.pi, np.pi, n)
        xy = np.clip(xy + rng.normal(0.0, 0.6, (n, 2)), 0.0, SIZE)
        ps = Perceptions.of(
            [perception(t, xy[i], (np.cos(yaw[i]), np.sin(yaw[i]))) for i in range(n)]
        )
        shared.update(ps, np.arange(n), np.arange(n))
        for i in range(n):
            alone_maps[i].row(0).update(ps[i])
        on = np.flatnonzero(rng.random(n) < 0.8)  # the rows not suppressed this tick
        fresh = on[rng.random(len(on)) < 0.02]  # and those reset first
        speeds = rng.uniform(0.3, 2.0, n)
        together.reset(fresh)
        outs = together.respond(on, ps, speeds[on].tolist(), on)  # rows on of the batch
        for i, out in zip(on.tolist(), outs, strict=True):
            if i in fresh:
                alone[i].reset(np.array([0]))
            (one,) = alone[i].respond(np.array([0]), Perceptions.of([ps[i]]), [float(speeds[i])])
            assert out.force.tobytes() == one.force.tobytes()
            assert out.triggered == one.triggered and out.info == one.info
            held += out.triggered
        searched += int(together.searched.sum())
    assert held > ticks and searched > 0
    for i in range(n):  # every robot drew from its own generator alone, as many times
        assert together.rngs[i].random() == alone[i].rngs[0].random()


def test_the_simulator_keeps_one_adaptive_wander_and_each_row_searches_its_brains_maps():
    sim = Simulation(bench_scenario(4, 2.0))
    for _ in range(3):
        sim.step()
    wander = sim.controllers[0].adaptive_wander.swarm
    assert wander.robots == 4
    for i, brain in enumerate(sim.controllers):
        row = brain.adaptive_wander
        assert row.swarm is wander and row.robot == i and row.maps is brain.maps
        assert brain.behaviors["adaptive_wander"] is row


# --- the search (steps 1-3) by what it means ------------------------------------------------


def _depth(maps: RobotMaps, robot: np.ndarray, c) -> int:
    """Chebyshev ring of coverage cell centre ``c`` around the robot's cell."""
    index = maps.coverage.grid.index_one
    return max(abs(index(c[0]) - index(robot[0])), abs(index(c[1]) - index(robot[1])))


def _free(maps: RobotMaps, c) -> bool:
    """The coverage cell at centre ``c`` has no entry and the obstacle cell holding it none."""
    g, og = maps.coverage.grid, maps.obstacle.grid
    return (
        maps.coverage.counts[g.index_one(c[0]), g.index_one(c[1])] == 0
        and maps.obstacle.counts[og.index_one(c[0]), og.index_one(c[1])] == 0
    )


def test_the_free_cells_are_the_nearest_unvisited_cells_without_obstacles_ring_by_ring():
    rng = np.random.default_rng(5)
    for _ in range(200):
        maps = swarm_maps(1).row(0)
        visit(maps, 0.0, [c for c in ALL_CELLS if rng.random() < 0.7])
        obstacles = rng.uniform(0.0, SIZE, (int(rng.integers(0, 20)), 3))
        maps.obstacle.map.add_per_cell(0.0, np.zeros(len(obstacles), dtype=int), obstacles)
        robot = rng.uniform(0.0, SIZE, 2)
        min_depth, max_depth, enough = (int(v) for v in rng.integers(1, [3, 8, 6]))
        max_depth = max(max_depth, min_depth)
        found = free_cells(maps.coverage, maps.obstacle, robot, min_depth, max_depth, enough)
        depths = [_depth(maps, robot, c) for c in found]
        assert all(_free(maps, c) for c in found) and depths == sorted(depths)  # ring by ring
        every = [maps.coverage.grid.center_one(i, j) for i, j in ALL_CELLS]
        free = [c for c in every if _free(maps, c) and _depth(maps, robot, c) > 0]
        for stop in range(1, max_depth + 1):  # deep enough with enough cells, or max_depth
            within = [c for c in free if _depth(maps, robot, c) <= stop]
            if stop >= min_depth and len(within) >= enough:
                break
        assert sorted(within) == sorted(map(tuple, found.tolist()))  # none left out


def test_the_angle_check_keeps_the_points_within_the_threshold_of_the_heading():
    rng = np.random.default_rng(6)
    points = rng.uniform(-50.0, 50.0, (400, 2))
    heading = np.array([np.cos(0.7), np.sin(0.7)])
    keep = angle_check(np.zeros(2), heading, points, np.radians(40.0))
    bearing = np.degrees(np.abs(np.angle(np.exp(1j * (np.arctan2(*points.T[::-1]) - 0.7)))))
    np.testing.assert_array_equal(keep, bearing < 40.0)


@pytest.mark.parametrize("small_pairs", [0, 10**9])  # the array and the float path
def test_the_crash_density_is_the_share_of_the_rectangles_rows_holding_an_obstacle(
    monkeypatch, small_pairs
):
    monkeypatch.setattr(wander_point, "SMALL_PAIRS", small_pairs)
    maps = swarm_maps(1).row(0)
    obstacle = maps.obstacle  # 8 m cells
    robot = np.array([4.0, 4.0])  # row 0
    points = np.array([[60.0, 52.0], [60.0, 4.0]])  # rows 0-6: 7 rows; row 0 alone: 1 row
    np.testing.assert_array_equal(crash_density(obstacle, robot, points), [0.0, 0.0])
    for k, row in enumerate((1, 2, 4, 5), start=1):  # Fig 30: 4 of the 7 rows hold obstacles
        obstacle.map.add(0.0, [0], np.array([[30.0, 8.0 * row + 4.0, 0.0]]))
        obstacle.map.add(0.0, [0], np.array([[31.0, 8.0 * row + 5.0, 0.0]]))  # the same row
        assert crash_density(obstacle, robot, points)[0] == pytest.approx(k / 7)
    obstacle.map.add(0.0, [0], np.array([[90.0, 20.0, 0.0]]))  # outside the rectangle
    density = crash_density(obstacle, robot, points)
    assert density[0] == pytest.approx(4 / 7) and density[1] == 0.0
