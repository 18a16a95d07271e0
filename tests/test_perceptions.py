"""The swarm's perception of a tick as columns (``mjswarm.perceptions.Perceptions``): its per-robot
objects say what the columns say, field by field, and a pass's rows of the ragged readings
(obstacle points, robot detections) are those robots' readings, robot after robot."""

from __future__ import annotations

import dataclasses

import numpy as np

from mjswarm.bench import bench_scenario
from mjswarm.perceptions import Perceptions
from mjswarm.sim import Simulation
from mjswarm.types import Perception, RobotDetections, TargetDetection, TaskKind


def robot(rng: np.random.Generator, i: int) -> Perception:
    """Robot ``i`` with random readings: some see obstacles, robots, targets, steep ground."""
    k, m = int(rng.integers(0, 3)) * int(rng.integers(0, 9)), int(rng.integers(0, 5))
    targets = tuple(
        TargetDetection(j, j, TaskKind.UNCORRELATED, 0, 1, 5.0, 0, True, rng.normal(size=3), 2.0)
        for j in range(int(rng.integers(0, 3)))
    )
    return Perception(
        robot_id=i,
        time=1.5,
        position=rng.normal(size=3),
        yaw=float(rng.uniform(-3, 3)),
        heading=rng.normal(size=3),
        velocity=rng.normal(size=3),
        terrain_normal=rng.normal(size=3),
        primary_type=int(rng.integers(3)),
        has_comm_unit=bool(rng.random() < 0.5),
        targets=targets,
        robots=RobotDetections(rng.integers(0, 50, m), rng.normal(size=(m, 3)), rng.random(m)),
        obstacle_points=rng.normal(size=(k, 3)),
        steep_points=rng.normal(size=(int(rng.integers(0, 3)), 3)),
        wheel_speeds=rng.normal(size=2),
        chassis_contact=bool(rng.random() < 0.5),
        tipped=bool(rng.random() < 0.5),
        target_lock_ok=bool(rng.random() < 0.5),
    )


def same(a: Perception, b: Perception) -> bool:
    """Every field of ``a`` equals ``b``'s (arrays element by element)."""
    for f in dataclasses.fields(Perception):
        x, y = getattr(a, f.name), getattr(b, f.name)
        if isinstance(x, RobotDetections):
            x, y = (x.ids, x.positions, x.distances), (y.ids, y.positions, y.distances)
            if not all(np.array_equal(u, v) for u, v in zip(x, y, strict=True)):
                return False
        elif isinstance(x, np.ndarray) or isinstance(y, np.ndarray):
            if np.shape(x) != np.shape(y) or not np.array_equal(x, y):
                return False
        elif x != y:
            return False
    return True


def test_a_batchs_robots_are_what_its_columns_say():
    rng = np.random.default_rng(3)
    given = [robot(rng, i) for i in range(40)]
    batch = Perceptions.of(given)
    assert batch[7] is given[7] and Perceptions.of(batch) is batch
    rebuilt = dataclasses.replace(batch)  # the same columns, its robots built from them
    assert len(rebuilt) == 40
    assert all(same(a, b) for a, b in zip(given, rebuilt, strict=True))
    assert set(vars(rebuilt[0])) == {f.name for f in dataclasses.fields(Perception)}


def test_a_passs_ragged_rows_are_its_robots_readings_in_order():
    rng = np.random.default_rng(4)
    given = [robot(rng, i) for i in range(30)]
    batch = Perceptions.of(given)
    at = np.array([5, 0, 29, 5, 12, 3])
    counts, points = batch.obstacles(at)
    assert counts.tolist() == [len(given[i].obstacle_points) for i in at]
    assert np.array_equal(points, np.concatenate([given[i].obstacle_points for i in at]))
    counts, positions = batch.detected(at)
    assert counts.tolist() == [len(given[i].robots) for i in at]
    assert np.array_equal(positions, np.concatenate([given[i].robots.positions for i in at]))
    assert len(batch.obstacles(at[:0])[1]) == 0


def test_the_sensors_batch_builds_each_robots_readings_from_its_columns():
    sim = Simulation(bench_scenario(30, 2.0))
    for _ in range(3):
        sim.step()
    batch = sim.detect(sim.backend.state())
    assert isinstance(batch, Perceptions) and len(batch) == 30
    copy = Perceptions.of(list(batch))  # its robots' readings gathered back into columns
    for name in ("position", "heading", "velocity", "terrain_normal", "wheel_speeds", "yaw"):
        assert np.array_equal(getattr(copy, name), getattr(batch, name))
    all_rows = batch.rows(None)
    for a, b in ((copy.obstacles, batch.obstacles), (copy.detected, batch.detected)):
        for x, y in zip(a(all_rows), b(all_rows), strict=True):
            assert np.array_equal(x, y)
    assert np.count_nonzero(np.diff(batch.robot_offsets)) > 0  # robots saw each other


def test_a_batch_builds_a_robots_object_only_when_it_is_read():
    rng = np.random.default_rng(5)
    given = [robot(rng, i) for i in range(12)]
    batch = dataclasses.replace(Perceptions.of(given))  # its columns only
    assert same(batch[-2], given[10]) and batch[10] is batch[-2]  # built once, then kept
    assert [p is not None for p in batch._objects].count(True) == 1  # robot 10 only
    assert same(batch[7], given[7]) and [p is None for p in batch._objects].count(False) == 2
    assert all(same(a, b) for a, b in zip(given, batch, strict=True))  # every robot, in order


def test_a_batch_says_which_robots_see_another_robot_within_a_distance():
    rng = np.random.default_rng(6)
    given = [robot(rng, i) for i in range(25)]
    batch = Perceptions.of(given)
    at = np.array([3, 0, 24, 3, 11])
    for d in (0.0, 0.3, 0.7, 2.0):
        want = [bool((given[i].robots.distances < d).any()) for i in at]
        assert batch.sees_robot_within(at, d).tolist() == want
    assert len(batch.sees_robot_within(at[:0], 1.0)) == 0
