"""Sensor noise taken for all robots at once: each robot's values are its own generator's, in
the order its sensors use them (ray ranges, then hit distances), and a wall 2 m ahead is seen
2 m ahead, with that noise."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mjswarm.scenario import default_scenario
from mjswarm.sensor_noise import NormalStreams
from mjswarm.sim import Simulation
from tests.helpers import ConstantWheels

BOX = "{shape='box', position=[80.0, 80.0], size=[2.0, 2.0], height=1.0, yaw=0.0}"


@pytest.mark.parametrize("block", [1, 7, 1024])
def test_each_robot_gets_its_own_generators_values_in_order(block):
    seeds = np.random.SeedSequence(3).spawn(5)
    twins = [np.random.default_rng(s) for s in seeds]
    streams = NormalStreams([np.random.default_rng(s) for s in seeds], block=block)
    rng = np.random.default_rng(0)
    for step in range(200):
        robots = np.sort(rng.choice(5, int(rng.integers(0, 6)), replace=False))
        if step % 2:
            counts = rng.integers(0, 40 if step == 101 else 9, len(robots))
            got = streams.take(robots, counts)
            want = [twins[i].standard_normal(c) for i, c in zip(robots, counts, strict=True)]
            np.testing.assert_array_equal(got, np.concatenate([np.zeros(0), *want]))
        else:
            k = int(rng.integers(0, 9))
            got = streams.rows(robots, k)
            want = [twins[i].standard_normal(k) for i in robots]
            np.testing.assert_array_equal(got, np.array(want).reshape(len(robots), k))
    taken = streams.drawn.copy()
    assert (taken > 0).all()
    for i, twin in enumerate(twins):  # the next value is still the generator's next one
        assert streams.take(np.array([i]), np.array([1]))[0] == twin.standard_normal()
    assert np.array_equal(streams.drawn, taken + 1)


@pytest.fixture()
def boxed() -> Simulation:
    """Two robots, one 2 × 2 m box centred at (80, 80) m, no other obstacle (not run)."""
    scenario = default_scenario(
        ["swarm.count=2", "world.obstacles.density=0.0", f"world.obstacles.items=[{BOX}]"]
    )
    return Simulation(scenario, controller_factory=lambda i, s, d, r: ConstantWheels(0.0, 0.0))


def _facing_the_box(sim: Simulation) -> tuple[np.ndarray, np.ndarray]:
    """Robot 0 2 m before the box's face at x = 79 m, facing +x; robot 1 far from anything."""
    origins = np.array([[77.0, 80.0, 0.5], [25.0, 25.0, 0.5]])
    return origins, np.repeat(np.eye(3)[None], sim.n, axis=0)


def _points(sensors, origins: np.ndarray, xmat: np.ndarray) -> list[np.ndarray]:
    """Each robot's obstacle points (k_i, 3) m (its rows of the sensor's flat points)."""
    offsets, points = sensors.obstacle_points(origins, xmat)
    return [points[s:e] for s, e in zip(offsets[:-1], offsets[1:], strict=True)]


def test_a_wall_two_metres_ahead_gives_points_two_metres_ahead(boxed):
    s = boxed.sensors
    s.health.noise_scale[:] = 0.0
    origins, xmat = _facing_the_box(boxed)
    points = _points(s, origins, xmat)
    ahead = points[0][np.argmin(np.abs(points[0][:, 1] - 80.0))]
    np.testing.assert_allclose(ahead, [79.0, 80.0, 0.5], atol=1e-9)
    assert np.allclose(points[0][:, 0], 79.0) and len(points[1]) == 0
    k = len(s.ray_angles)
    assert np.array_equal(s.noise.drawn, [k + len(points[0]), k])  # ranges, then hits


def test_noisy_hits_use_the_robots_values_after_its_ray_ranges(boxed):
    s = boxed.sensors
    seed_state = s.noise.rngs[0].bit_generator.state
    origins, xmat = _facing_the_box(boxed)
    points = _points(s, origins, xmat)[0]
    twin = np.random.default_rng()
    twin.bit_generator.state = seed_state
    k = len(s.ray_angles)
    ranges = s.cfg.odsr * (1 + s.cfg.noise * twin.standard_normal(k))
    ahead = np.cos(s.ray_angles) > 0
    true = np.where(ahead, 2.0 / np.where(ahead, np.cos(s.ray_angles), 1), np.inf)
    hit = (np.abs(np.tan(s.ray_angles)) * 2.0 <= 1.0) & ahead & (true < ranges)
    noise = twin.standard_normal(int(hit.sum()))
    want = true[hit] * (1 + s.cfg.noise * noise)
    got = np.linalg.norm(points - origins[0], axis=1)
    np.testing.assert_allclose(got, want, rtol=1e-9)


def test_a_blinded_sector_and_a_dead_sensor_see_nothing_and_draw_nothing(boxed):
    s = boxed.sensors
    origins, xmat = _facing_the_box(boxed)
    s.health.dead_sector[0] = (-math.pi / 2, math.pi)  # the half ahead
    s.health.obstacle_ok[1] = False
    points = _points(s, origins, xmat)
    assert len(points[0]) == 0 and len(points[1]) == 0
    assert s.noise.drawn.tolist() == [len(s.ray_angles), 0]
