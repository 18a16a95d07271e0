"""The stateless stages written once for many robots (issues 8, 18): a robot's answer in a pass
does not depend on the others in it, one robot is a pass of one, and the answers mean what the
thesis says (boundary points stay on one obstacle, tangents follow it, wheels obey the drive)."""

from __future__ import annotations

import numpy as np
import pytest

from controllers.behaviors.base import Answers
from controllers.behaviors.obstacle_avoidance import (
    ObstacleAvoidance,
    boundary_points,
    boundary_tangents,
)
from controllers.behaviors.robot_separation import RobotSeparation
from controllers.behaviors.target_reaching import TargetReaching
from controllers.fields import table1
from controllers.lowlevel import DiffDriveParams, command_from_force, commands_from_forces
from mjswarm.bench import bench_scenario
from mjswarm.perceptions import Perceptions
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


def perceptions(seed: int, n: int) -> Perceptions:
    """``n`` robots' perceptions (:func:`perception`) drawn from ``seed``, as a batch."""
    rng = np.random.default_rng(seed)
    return Perceptions.of([perception(rng, i) for i in range(n)])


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
def test_a_robots_answer_does_not_depend_on_the_others_in_the_pass(name):
    behavior = BEHAVIORS[name]
    ps = perceptions(12, 120)
    everyone = behavior.respond_all(ps)
    some = list(range(3, 120, 7))
    passes = [(some, behavior.respond_all(ps, np.array(some)))]  # some rows of the batch
    passes += [([i], behavior.respond_all(Perceptions.of([ps[i]]))) for i in some[:5]]  # alone
    for members, answers in passes:
        for i, got in zip(members, answers, strict=True):
            assert got.force.tobytes() == everyone[i].force.tobytes()
            assert got.triggered == everyone[i].triggered and got.info == everyone[i].info
    tangential = sum(out.info.get("tangential", 0.0) > 0.0 for out in everyone)
    assert tangential > 10 or not name.startswith("obstacle")  # the tangential fit ran


@pytest.mark.parametrize("name", sorted(BEHAVIORS))
def test_a_passes_columns_are_its_robots_answers(name):
    # what the coordination reads (columns) is what each robot's response says
    behavior = BEHAVIORS[name]
    ps = perceptions(16, 60)
    answers = behavior.respond_all(ps)
    nearest = answers.column("nearest", np.inf)
    for j, out in enumerate(answers):
        assert out.force.tobytes() == answers.force[j].tobytes()
        assert out.triggered == answers.triggered[j]
        assert nearest[j] == out.info.get("nearest", np.inf)
    assert np.isinf(nearest).any() and np.isfinite(nearest).any()  # some see nothing
    # rows answered apart and merged back are the rows answered together
    odd, even = np.arange(1, 60, 2), np.arange(0, 60, 2)
    parts = [(r, behavior.respond_all(ps, r)) for r in (odd, even)]
    merged = Answers.merged(parts, 60)
    assert merged.force.tobytes() == answers.force.tobytes()
    assert [o.info for o in merged] == [o.info for o in answers]


def test_answers_wrapped_from_responses_read_back_as_those_responses():
    ps = perceptions(17, 8)
    outs = list(BEHAVIORS["robot_separation"].respond_all(ps))
    wrapped = Answers.of(outs)
    assert [wrapped[j] for j in range(8)] == outs
    assert wrapped.column("count", 0.0).tolist() == [o.info.get("count", 0.0) for o in outs]
    first = Answers.of(outs).placed(np.arange(2, 10), 10)[0]  # no robot's answer there
    assert not first.triggered and not np.any(first.force) and not first.info


@pytest.mark.parametrize("name", sorted(BEHAVIORS))
def test_repulsions_point_away_from_what_was_sensed(name):
    behavior = BEHAVIORS[name]
    obstacles = name.startswith("obstacle")
    ps = perceptions(15, 200)
    pushed = 0
    for p, out in zip(ps, behavior.respond_all(ps), strict=True):
        sensed = p.obstacle_points if obstacles else p.robots.positions
        away = p.position - np.asarray(sensed).reshape(-1, 3)
        dist = np.linalg.norm(away, axis=1)
        if not obstacles:
            away, dist = away[dist <= behavior.rsdsr], dist[dist <= behavior.rsdsr]
        if len(dist) == 0:  # nothing sensed (within RSDSR): no force
            assert not out.triggered and not np.any(out.force) and not out.info
            continue
        assert out.info["nearest"] == pytest.approx(dist.min(), rel=1e-12)
        if out.info.get("tangential", 0.0) == 0.0 and np.any(out.force):
            assert np.max(away @ out.force) > 0.0  # a sum of pushes away from each of them
            pushed += 1
        if obstacles and dist.min() >= 9.0:  # beyond the repulsive reach x3 = 9 m (ODSR 10)
            assert not out.triggered and not np.any(out.force)
        if not obstacles:
            assert out.info["count"] == len(dist)
    assert pushed > 20


def test_boundary_points_of_each_robot_stay_on_the_obstacle_around_its_nearest_particle():
    rng = np.random.default_rng(15)
    sets, nearest, walls = [], [], []
    for _ in range(50):
        near = np.column_stack([np.full(9, 1.0), np.linspace(-2.0, 2.0, 9)])  # 0.5 m apart
        far = near + [rng.uniform(1.2, 3.0), 0.0]  # a second wall, more than the gap away
        pts = np.concatenate([near, far])[rng.permutation(18)]
        sets.append(pts)
        walls.append(pts[:, 0] < 1.1)
        nearest.append(int(np.flatnonzero(walls[-1])[rng.integers(9)]))
    for n in (3, 7, 20):
        for chosen, first, on_wall in zip(
            boundary_points(sets, nearest, n, 0.6), nearest, walls, strict=True
        ):
            assert chosen[0] == first and len(chosen) == min(n, 9)
            assert on_wall[chosen].all()  # the second wall is not mixed in
    alone = boundary_points([sets[0]], [nearest[0]], 7, 0.0)  # no link: the particle alone
    assert alone[0].tolist() == [nearest[0]]


def test_boundary_tangents_follow_lines_and_circles():
    rng = np.random.default_rng(16)
    sets, robots, want = [], [], []
    for _ in range(100):
        angle = rng.uniform(-np.pi, np.pi)
        along = np.array([np.cos(angle), np.sin(angle)])
        k = int(rng.integers(2, 8))
        line = np.outer(np.linspace(0.0, 2.0, k), along) * rng.choice([-1.0, 1.0])
        sets.append(line)
        robots.append(np.array([-along[1], along[0]]) * rng.uniform(0.5, 3.0))
        want.append(along)
        ang = np.radians(np.arange(-40, 41, 10))  # a circle of radius 3 around (3, 0)
        circle = np.column_stack([3 - 3 * np.cos(ang), 3 * np.sin(ang)])
        sets.append(circle[np.argsort(np.abs(ang), kind="stable")])
        robots.append(np.array([-rng.uniform(0.5, 3.0), 0.0]))
        want.append(np.array([0.0, 1.0]))
    tangents = boundary_tangents(sets, np.array(robots))
    np.testing.assert_allclose(np.linalg.norm(tangents, axis=1), 1.0)
    np.testing.assert_allclose(np.abs(np.einsum("ij,ij->i", tangents, want)), 1.0, atol=1e-9)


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


def test_the_simulator_steps_a_swarm_as_each_brain_would_alone():
    together, alone = swarm_and_alone(24)
    assert len(together) == 24
    for x, y in zip(together, alone, strict=True):
        np.testing.assert_allclose(x.force, y.force, rtol=1e-9, atol=1e-9)
        assert x.wheels.left == pytest.approx(y.wheels.left, rel=1e-9, abs=1e-9)
        assert x.wheels.right == pytest.approx(y.wheels.right, rel=1e-9, abs=1e-9)
        assert x.activity == y.activity and x.behavior_forces.keys() == y.behavior_forces.keys()


def robots_on_slopes(rng: np.random.Generator, n: int) -> tuple[np.ndarray, np.ndarray]:
    """Terrain normals (n, 3) tilted up to 0.4 rad and headings (n, 3) on their planes."""
    tilt = rng.uniform(0.0, 0.4, n)
    azimuth = rng.uniform(-np.pi, np.pi, n)
    normals = np.column_stack(
        [np.sin(tilt) * np.cos(azimuth), np.sin(tilt) * np.sin(azimuth), np.cos(tilt)]
    )
    yaw = rng.uniform(-np.pi, np.pi, n)
    headings = np.column_stack([np.cos(yaw), np.sin(yaw), np.zeros(n)])
    headings -= np.einsum("ij,ij->i", headings, normals)[:, None] * normals
    return normals, headings / np.linalg.norm(headings, axis=1)[:, None]


def test_wheel_commands_turn_towards_the_force_on_the_terrain_plane_within_the_wheel_limit():
    rng = np.random.default_rng(17)
    drive = DiffDriveParams()
    n = 500
    normals, headings = robots_on_slopes(rng, n)
    left_of = np.cross(normals, headings)  # on the plane, 90° CCW of the heading
    turn = rng.uniform(-1.0, 1.0, n)
    size = rng.choice([1e-10, 0.5, 5.0, 60.0], n)
    push = rng.standard_normal(n) * 10.0  # along the normal: ignored
    forces = (headings + turn[:, None] * left_of) * size[:, None] + push[:, None] * normals
    forces[::50] = 0.0  # no force: the robot stops
    left, right = commands_from_forces(forces, normals, headings, drive)
    limit = drive.max_wheel_speed
    assert np.all(np.abs(left) <= limit * (1 + 1e-12)) and np.all(
        np.abs(right) <= limit * (1 + 1e-12)
    )
    still = np.zeros(n, dtype=bool)
    still[::50] = True
    still |= size < 1e-9
    assert np.all(left[still] == 0.0) and np.all(right[still] == 0.0)
    moving = ~still & (np.abs(turn) > 1e-3)
    assert np.all(np.sign(right - left)[moving] == np.sign(turn)[moving])  # CCW: left turn
    assert np.all(left[~still] + right[~still] > 0.0)  # within 90°: forward
    # straight ahead along the plane, whatever pushes along the normal: no turn, and a force of
    # 10 (full_speed_force 20) drives at half the maximum speed
    sl, sr = commands_from_forces(
        headings * 10.0 + push[:, None] * normals, normals, headings, drive
    )
    np.testing.assert_allclose(sl, sr, atol=1e-9)
    np.testing.assert_allclose(sl, 0.5 * limit)


def test_one_robots_wheel_command_is_what_it_gets_in_the_pass():
    rng = np.random.default_rng(18)
    drive = DiffDriveParams()
    normals, headings = robots_on_slopes(rng, 40)
    forces = rng.standard_normal((40, 3)) * 20.0
    velocities = headings * rng.uniform(0.0, 4.0, (40, 1))  # some over max_speed: speed hold
    left, right = commands_from_forces(forces, normals, headings, drive, velocities)
    z = np.zeros(3)
    for i in range(40):
        p = Perception(i, 0.0, z, 0.0, headings[i], velocities[i], normals[i], 0, False)
        alone = command_from_force(forces[i], p, drive)
        assert (alone.left, alone.right) == pytest.approx((left[i], right[i]), rel=1e-12, abs=1e-12)


def test_the_swarm_keeps_one_map_structure_and_each_robot_reads_its_own_row():
    sim = Simulation(bench_scenario(6, 2.0))
    for _ in range(6):  # 0.6 s: map updates at 0 and 0.5 s (every 0.5 s, §3.2.3.5)
        sim.step()
    swarm = sim.controllers[0].maps.swarm
    assert all(c.maps.swarm is swarm and c.maps.robot == i for i, c in enumerate(sim.controllers))
    assert swarm.coverage.counts.shape[0] == 6
    here = sim.backend.state().position
    for i, brain in enumerate(sim.controllers):
        assert brain.maps.coverage.entries == 2
        visits = swarm.coverage.live(i).positions
        assert np.linalg.norm(visits - here[i], axis=1).max() < 1.0  # its own visits only
        assert brain.memory()["coverage"] == (2, 64)


def test_goal_attractions_of_a_pass_pull_each_robot_to_its_own_goal():
    tr = TargetReaching(T1["target_reaching"])
    rng = np.random.default_rng(18)
    ps = perceptions(18, 40)
    goals = [
        None if j % 4 == 0 else ps[j].position + rng.normal(0.0, 8.0, 3) * [1, 1, 0]
        for j in range(40)
    ]
    together = tr.respond_goals(ps, goals)
    for j, (p, goal) in enumerate(zip(ps, goals, strict=True)):
        (alone,) = tr.respond_goals(Perceptions.of([p]), [goal])  # a pass of one
        assert alone.force.tobytes() == together.force[j].tobytes()
        if goal is None:  # no goal: no answer
            assert not together[j].triggered and not together[j].info
            continue
        d = float(np.linalg.norm(goal - p.position))
        assert together[j].info["distance"] == pytest.approx(d)
        mag = tr.params.at(d)
        assert np.linalg.norm(together.force[j]) == pytest.approx(mag)
        if mag > 0.0:
            assert together.force[j] @ (goal - p.position) > 0.0  # towards the goal
