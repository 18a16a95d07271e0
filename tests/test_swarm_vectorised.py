"""The stateless behaviors answered for many robots in one vectorised pass (issue 8) agree with
the same behaviors answered one robot at a time, and the simulator's swarm step uses them."""

from __future__ import annotations

import numpy as np
import pytest

from controllers.behaviors.base import VECTORISE_FROM, Stimulus
from controllers.behaviors.obstacle_avoidance import (
    ObstacleAvoidance,
    boundary_points,
    boundary_points_all,
    boundary_tangent,
    boundary_tangents,
)
from controllers.behaviors.robot_separation import RobotSeparation
from controllers.fields import table1
from controllers.lowlevel import DiffDriveParams, command_from_force, commands_from_forces
from mjswarm.bench import bench_scenario
from mjswarm.sim import Simulation
from mjswarm.types import Perception, RobotDetections

T1 = table1(psr=10.0, odsr=10.0, rsdsr=10.0, cr=50.0)


def random_particles(rng: np.random.Generator) -> np.ndarray:
    """Obstacle particles (k, 2) m: clustered, sometimes on a 0.1 m grid (distance ties)."""
    k = int(rng.integers(1, 40))
    pts = rng.standard_normal((k, 2)) * rng.choice([0.3, 1.0, 3.0])
    return np.round(pts, 1) if rng.random() < 0.3 else pts


def perception(rng: np.random.Generator, robot_id: int) -> Perception:
    """A robot somewhere in a 20 m square with a wall or a cluster of particles near it (or
    none), some other robots around, heading anywhere."""
    me = np.array([*rng.uniform(0.0, 20.0, 2), 0.3])
    yaw = float(rng.uniform(-np.pi, np.pi))
    kind = rng.integers(3)
    if kind == 0:  # a wall segment 0.5-6 m away, one particle per ray
        d = rng.uniform(0.5, 6.0)
        ys = np.linspace(-3.0, 3.0, int(rng.integers(2, 30)))
        pts = np.column_stack([np.full_like(ys, d), ys, np.zeros_like(ys)])
    elif kind == 1:
        xy = random_particles(rng) + rng.uniform(-4.0, 4.0, 2)
        pts = np.column_stack([xy, np.zeros(len(xy))])
    else:
        pts = np.zeros((0, 3))
    k = int(rng.integers(0, 12))
    others = me + rng.standard_normal((k, 3)) * np.array([6.0, 6.0, 0.05])
    seen = RobotDetections(np.arange(k), others, np.zeros(k))
    return Perception(
        robot_id=robot_id,
        time=0.0,
        position=me,
        yaw=yaw,
        heading=np.array([np.cos(yaw), np.sin(yaw), 0.0]),
        velocity=np.zeros(3),
        terrain_normal=np.array([0.0, 0.0, 1.0]),
        primary_type=0,
        has_comm_unit=True,
        robots=seen,
        obstacle_points=me + pts if len(pts) else pts,
    )


def perceptions(seed: int, n: int) -> list[Perception]:
    """``n`` robots' perceptions (:func:`perception`) drawn from ``seed``."""
    rng = np.random.default_rng(seed)
    return [perception(rng, i) for i in range(n)]


BEHAVIORS = {
    "obstacle_avoidance": ObstacleAvoidance(
        T1["obstacle_repulsive"], T1["obstacle_tangential"], n_points=7, gap=1.0
    ),
    "obstacle_avoidance_16_rays": ObstacleAvoidance(
        T1["obstacle_repulsive"], T1["obstacle_tangential"], n_points=4, gap=0.5
    ),
    "robot_separation": RobotSeparation(T1["robot_separation"], 9.0),
}


@pytest.mark.parametrize("name", sorted(BEHAVIORS))
def test_one_vectorised_pass_agrees_with_one_robot_at_a_time(name):
    behavior = BEHAVIORS[name]
    ps = perceptions(11, 300)
    together = behavior.respond_vectorised(ps)
    tangential = 0
    for p, got in zip(ps, together, strict=True):
        want = behavior.respond_alone(p)
        assert got.triggered == want.triggered
        assert got.info.keys() == want.info.keys()
        for key, value in want.info.items():
            assert got.info[key] == pytest.approx(value, rel=1e-12, abs=1e-12), key
        np.testing.assert_allclose(got.force, want.force, rtol=1e-12, atol=1e-12)
        tangential += want.info.get("tangential", 0.0) > 0.0
    if name.startswith("obstacle"):
        assert tangential > 30  # the tangential fit was exercised, not only the repulsion


@pytest.mark.parametrize("name", sorted(BEHAVIORS))
def test_a_robots_answer_does_not_depend_on_the_others_in_the_pass(name):
    behavior = BEHAVIORS[name]
    ps = perceptions(12, 120)
    everyone = behavior.respond_vectorised(ps)
    some = list(range(3, 120, 7))
    subset = behavior.respond_vectorised([ps[i] for i in some])
    for i, got in zip(some, subset, strict=True):
        assert got.force.tobytes() == everyone[i].force.tobytes()
        assert got.triggered == everyone[i].triggered and got.info == everyone[i].info


def test_few_robots_are_answered_one_at_a_time_bit_for_bit():
    behavior = BEHAVIORS["obstacle_avoidance"]
    ps = perceptions(13, VECTORISE_FROM - 1)
    for p, got in zip(ps, behavior.respond_all(ps), strict=True):
        want = behavior.respond_alone(p)
        assert got.force.tobytes() == want.force.tobytes() and got.info == want.info


def test_a_precomputed_answer_is_what_the_behavior_responds():
    behavior = BEHAVIORS["robot_separation"]
    p = perception(np.random.default_rng(14), 0)
    answer = behavior.respond_vectorised([p])[0]
    assert behavior.respond(Stimulus(p, precomputed={behavior.name: answer})) is answer


def test_boundary_points_of_many_robots_are_each_robots_own():
    rng = np.random.default_rng(15)
    for n, gap in ((7, 1.0), (3, 0.3), (20, 0.0), (1, 2.0)):
        sets = [random_particles(rng) for _ in range(200)]
        nearest = [int(rng.integers(len(s))) for s in sets]
        together = boundary_points_all(sets, nearest, n, gap)
        for s, i, got in zip(sets, nearest, together, strict=True):
            want = boundary_points(s, i, n, gap)
            assert got.dtype == want.dtype and got.tolist() == want.tolist()


def test_boundary_tangents_of_many_robots_are_the_least_squares_fits():
    rng = np.random.default_rng(16)
    sets = [random_particles(rng)[: int(rng.integers(1, 9))] for _ in range(400)]
    robots = rng.standard_normal((400, 2)) * 2.0
    together = boundary_tangents(sets, robots)
    for s, r, got in zip(sets, robots, together, strict=True):
        np.testing.assert_allclose(got, boundary_tangent(s, r), rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(np.linalg.norm(together, axis=1), 1.0)


def swarm_and_alone(robots: int) -> tuple[list, list]:
    """One tick's outputs of the same simulation stepped by the swarm and brain by brain."""
    sc = bench_scenario(robots, 2.0)
    a, b = Simulation(sc), Simulation(sc)
    for _ in range(3):
        a.step()
        b.step()
    perceptions = a.detect(a.backend.state())
    together = a.decide(perceptions)
    alone = [
        c.step(p, inbox) for c, p, inbox in zip(b.controllers, perceptions, b.inboxes, strict=True)
    ]
    return together, alone


def test_the_simulator_steps_a_large_swarm_as_each_brain_alone_to_rounding():
    together, alone = swarm_and_alone(40)
    assert len(together) == 40
    for x, y in zip(together, alone, strict=True):
        np.testing.assert_allclose(x.force, y.force, rtol=1e-9, atol=1e-9)
        assert x.wheels.left == pytest.approx(y.wheels.left, rel=1e-9, abs=1e-9)
        assert x.wheels.right == pytest.approx(y.wheels.right, rel=1e-9, abs=1e-9)
        assert x.activity == y.activity and x.behavior_forces.keys() == y.behavior_forces.keys()


def test_the_simulator_steps_a_small_swarm_exactly_as_each_brain_alone():
    together, alone = swarm_and_alone(5)
    for x, y in zip(together, alone, strict=True):
        assert x.force.tobytes() == y.force.tobytes() and x.wheels == y.wheels


def test_wheel_commands_of_many_robots_are_the_robot_by_robot_ones():
    rng = np.random.default_rng(17)
    drive = DiffDriveParams()
    n = 500
    tilt = rng.uniform(0.0, 0.4, n)
    azimuth = rng.uniform(-np.pi, np.pi, n)
    normals = np.column_stack(
        [np.sin(tilt) * np.cos(azimuth), np.sin(tilt) * np.sin(azimuth), np.cos(tilt)]
    )
    yaw = rng.uniform(-np.pi, np.pi, n)
    headings = np.column_stack([np.cos(yaw), np.sin(yaw), np.zeros(n)])
    forces = rng.standard_normal((n, 3)) * rng.choice([1e-10, 0.5, 5.0, 60.0], (n, 1))
    forces[::50] = 0.0  # no force: the robot stops
    left, right = commands_from_forces(forces, normals, headings, drive)
    for i in range(n):
        p = Perception(
            robot_id=i,
            time=0.0,
            position=np.zeros(3),
            yaw=float(yaw[i]),
            heading=headings[i],
            velocity=np.zeros(3),
            terrain_normal=normals[i],
            primary_type=0,
            has_comm_unit=True,
        )
        want = command_from_force(forces[i], p, drive)
        assert left[i] == pytest.approx(want.left, rel=1e-9, abs=1e-9)
        assert right[i] == pytest.approx(want.right, rel=1e-9, abs=1e-9)
    assert (left != right).sum() > n // 2  # most robots turn, so the turn law was exercised
