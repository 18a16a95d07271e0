"""The behavior architecture on MuJoCo robots (thesis §6.1-6.2: Figs 47-52, Tables 8-9).

The brain (controllers/brain.py) was written on a kinematic point-robot harness; here it drives
the differential-drive robots of models/robots/diffdrive.xml, which turn at a finite rate,
carry 17.5 kg of inertia and need about 0.9 m to stop from 2.5 m/s. Chassis contacts come from
``sim.backend.collisions``; "reached" is the task machinery's completion (a robot engaged within
``tasks.arrival_radius`` for the task's Λ).

The wander-coverage comparison of Tables 8-9 runs the brain on a kinematic point robot (the
thesis's own model, §5.1) instead: its six runs last 3,400 simulated s, which take about 8 s
that way, and about 40 s (80 s on a loaded 2-core machine) in the MuJoCo or kinematic-backend
simulation, whose sensors, planner and stepping add about 0.8 ms a tick to the brain's 0.25 ms.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence

import mujoco
import numpy as np
import pytest

from controllers.behaviors.base import Stimulus
from controllers.behaviors.physical_situation import GOAL_MINIMUM, SwarmSituation
from controllers.behaviors.state_evaluation import bus_lines, unit_mask
from controllers.brain import Brain
from controllers.coverage import CoverageMeter
from controllers.lowlevel import DiffDriveParams
from controllers.maps import coverage_grid
from mjswarm.robot import CHASSIS_HALF_EXTENTS
from mjswarm.scenario import default_scenario
from mjswarm.sim import Simulation
from mjswarm.types import Perception, PlannerOutput
from mjswarm.world import obstacles as obstacle_lib

SHAPES = ("rectangular", "partially_concave", "concave", "strongly_concave")
CORNER = math.hypot(*CHASSIS_HALF_EXTENTS[:2])  # m: chassis centre to its corners (0.35)
UP = np.array([0.0, 0.0, 1.0])


class AllocatedTask:
    """Planner stand-in for a task the auction gave this robot (§4.2.2.4): the robot travels
    to it with the communication behavior (§3.2.3.6) — a target behind an obstacle is out of
    the primary sensor's line of sight, so this is how a robot heads for one — and holds
    (executing it) once within ``arrive`` m."""

    def __init__(self, task_id: int, position: np.ndarray, arrive: float) -> None:
        self.task_id, self.position, self.arrive = task_id, np.asarray(position, float), arrive

    def observe(self, perception: Perception, coverage: float) -> None:
        pass  # no fitness

    def step(self, perception: Perception, inbox, blocked=False) -> PlannerOutput:
        near = float(np.linalg.norm(perception.position[:2] - self.position[:2])) < self.arrive
        return PlannerOutput(
            goal=self.position.copy(),
            goal_kind="communication",
            hold=near,
            engaged_task=self.task_id,
            role="worker",
        )


def allocated(goal_xy) -> Callable:
    """Controller factory: robot 0's brain with task 1 at ``goal_xy`` allocated to it."""

    def make(i, scenario, drive, rng):
        goal = np.array([goal_xy[0], goal_xy[1], 0.3])
        planner = AllocatedTask(1, goal, scenario.allocation.arrive_distance)
        return Brain(i, scenario, drive, rng, planner=planner)

    return make


def one_task_world(size: float, start, goal, items: str, seed: int = 0, extra=()) -> list[str]:
    """Overrides: one robot at ``start`` facing +x, an uncorrelated task (Λ = 1 s) at ``goal``,
    the obstacle ``items`` (TOML) and boundary walls in a ``size`` m region."""
    return [
        f"world.size={size}",
        "world.obstacles.walls=true",
        f"world.obstacles.items={items}",
        f"run.seed={seed}",
        "swarm.count=1",
        "swarm.start='fixed'",
        f"swarm.positions=[[{start[0]}, {start[1]}]]",
        "swarm.start_yaw=0.0",
        "tasks.deployment='fixed'",
        f"tasks.specs=[{{kind='uncorrelated', count=1, execution_time=1.0, "
        f"positions=[[{goal[0]}, {goal[1]}]]}}]",
        *extra,
    ]


def clearance(prims: Sequence, positions: np.ndarray) -> float:
    """Smallest plan-view gap (m, ±1 cm) between the chassis corner circle around each robot
    centre (n, ≥2) and the obstacle primitives ``prims`` (-1 when they overlap)."""
    lo, hi = -1.0, 5.0
    if obstacle_lib.occupied(prims, positions[:, :2], margin=CORNER + lo).any():
        return lo
    while hi - lo > 0.01:  # bisection on the margin at which a centre becomes "occupied"
        mid = 0.5 * (lo + hi)
        if obstacle_lib.occupied(prims, positions[:, :2], margin=CORNER + mid).any():
            hi = mid
        else:
            lo = mid
    return lo


def run_until_done(sim: Simulation, limit: float, tasks: int = 1, watch=None) -> float | None:
    """Step until ``tasks`` tasks are completed (returns the time, s) or ``limit`` s pass
    (returns None); ``watch(record)`` is called every tick."""
    while sim.time < limit - 1e-9:
        record = sim.step()
        if watch is not None:
            watch(record)
        if sim.tasks.summary()["completed_tasks"] >= tasks:
            return sim.time
    return None


# --- §6.1.1, Figs 47-50: a target behind each test obstacle ------------------------------------


# Time to the target (MuJoCo, 2026-12-24, seeds 1-10): rectangular 20-50 s, partially concave
# 20-127 s, concave 49-166 s; strongly concave 62-236 s in 6 seeds, the others stay in the cup
# for a while (seeds 1, 7-9, 11, 12: 160-792 s) until the goal minimum's escapes get them out.
# The strongly concave shape is therefore checked over three seeds with a longer limit.
REACH = {  # shape → (seeds, limit s, seeds that must reach the target within it)
    "rectangular": ((1,), 240.0, 1),
    "partially_concave": ((1,), 240.0, 1),
    "concave": ((1,), 240.0, 1),
    "strongly_concave": ((1, 2, 3), 900.0, 2),
}


@pytest.mark.parametrize("shape", SHAPES)
def test_robot_reaches_a_target_behind_each_test_obstacle_without_chassis_contact(shape):
    # A 12 x 12 m shape whose opening faces the robot (-x); the robot starts 11 m in front of
    # it, the target lies 11 m behind it, 34 m away in all.
    items = f"[{{shape='{shape}', position=[30.0, 30.0], size=[12.0, 12.0], height=1.0}}]"
    seeds, limit, need = REACH[shape]
    reached = 0
    for seed in seeds:
        sc = default_scenario(one_task_world(60.0, (13.0, 30.0), (47.0, 30.0), items, seed=seed))
        sim = Simulation(sc, controller_factory=allocated((47.0, 30.0)))
        closest = [np.inf]

        def watch(record, sim=sim, closest=closest):
            closest[0] = min(closest[0], clearance(sim.world.obstacles, record.state.position))

        reached += run_until_done(sim, limit, watch=watch) is not None
        assert sim.backend.collisions[0] == 0, f"seed {seed}"
        # m between the chassis corner circle and the obstacle: one repulsive term per
        # obstacle lets the robot nearer a concave shape's inner wall than a per-particle
        # sum did (0.45 m); minutes in the strongly concave cup bring it to 0.28 m (seed 1)
        assert closest[0] > (0.2 if len(seeds) > 1 else 0.4), f"seed {seed}"
    assert reached >= need, f"target behind the {shape} obstacle reached in {reached} of {seeds}"


def test_goal_minimum_fires_when_the_goal_gets_no_nearer_and_lets_the_robot_wander():
    # A robot circling 2 m around (0, 0) at 2 m/s, its goal 20 m away: it keeps moving (so the
    # 0.5 m-in-5 s test never fires) but gets no nearer than its best for 10 s.
    ps = SwarmSituation(
        1,
        5.0,
        0.5,
        0.5,
        3.0,
        (10.0, 10.0, 10.0),
        0.1,
        progress_window=10.0,
        progress_distance=1.0,
        progress_escape_time=20.0,
        rngs=[np.random.default_rng(0)],
    ).row(0)
    goal = np.array([20.0, 0.0, 0.0])

    def at(t, xy):
        return Perception(
            0,
            t,
            np.array([xy[0], xy[1], 0.0]),
            0.0,
            np.array([1.0, 0.0, 0.0]),
            np.zeros(3),
            UP,
            0,
            True,
            wheel_speeds=np.array([20.0, 20.0]),
        )

    circling = [
        ps.update(at(0.1 * k, 2.0 * np.array([math.cos(0.1 * k), math.sin(0.1 * k)])), False, goal)
        for k in range(400)
    ]
    onsets = [k for k, s in enumerate(circling) if s.onset]
    assert onsets and all(s.stuck == GOAL_MINIMUM for s in circling[onsets[0] : onsets[0] + 200])
    assert 100 <= onsets[0] <= 170  # 10 s after the last 1 m improvement (best ≈ 18 m at t ≈ 0)
    assert np.all(np.abs(circling[onsets[0]].noise) <= 10.0)
    onset = circling[onsets[0]]
    lines = bus_lines(
        np.array([False]),
        np.array([onset.stuck]),
        np.array([True]),
        np.array([False]),
        unit_mask(()),
    )
    assert lines.names("inhibit") == {"target_reaching", "communication"}  # adaptive may act
    approaching = SwarmSituation(
        1,
        5.0,
        0.5,
        0.5,
        3.0,
        (10.0,) * 3,
        0.1,
        progress_window=10.0,
        rngs=[np.random.default_rng(0)],
    ).row(0)
    walk = [approaching.update(at(0.1 * k, (0.1 * k, 0.0)), False, goal) for k in range(190)]
    assert all(s.stuck == 0 for s in walk)  # 1 m/s towards the goal


def test_robot_trapped_in_the_cup_finds_a_goal_minimum_and_gets_out():
    # Inside the U (concave opening towards -x), the goal straight behind its back wall.
    items = "[{shape='concave', position=[30.0, 30.0], size=[12.0, 12.0], height=1.0}]"
    cup = [(29.0, 30.0), (47.0, 30.0), items]
    sc = default_scenario(one_task_world(60.0, *cup, seed=1))
    sim = Simulation(sc, controller_factory=allocated((47.0, 30.0)))
    kinds = []
    done = run_until_done(sim, 150.0, watch=lambda r: kinds.append(r.outputs[0].activity))
    first = next(k for k, a in enumerate(kinds) if a["physical_situation"] == GOAL_MINIMUM)
    assert 10.0 <= 0.1 * first <= 15.0  # 10 s without progress, once it met the back wall
    assert done is not None and sim.backend.collisions[0] == 0  # out and at the target (57 s)
    # Without the progress check (the position check only) it is still in the cup after 60 s.
    literal = default_scenario(
        one_task_world(60.0, *cup, seed=1, extra=["behaviors.stuck_progress_window=0"])
    )
    sim = Simulation(literal, controller_factory=allocated((47.0, 30.0)))
    assert run_until_done(sim, 60.0) is None
    x, y = sim.backend.state().position[0, :2]
    assert 24.0 < x < 36.0 and 24.0 < y < 36.0


# --- §6.1.2, Figs 51-52: robots on crossing paths ---------------------------------------------

CROSSINGS = {  # name: (start 0, start 1, source of robot 0's type, source of robot 1's type)
    "head_on": ((15.0, 30.0), (24.0, 30.3), (22.5, 30.3), (16.5, 30.0)),
    "right_angle": ((15.0, 30.0), (19.0, 26.25), (22.5, 30.0), (19.0, 33.75)),
}
CLEARANCE = 2.0  # m, chassis centre to chassis centre (robots are 0.6 m long, 0.7 m wide)


def face(sim: Simulation, yaws) -> None:
    """Turn each robot's free joint to heading ``yaws[i]`` (rad) before the run starts."""
    for i, yaw in enumerate(yaws):
        adr = sim.backend.qpos_adr[i]
        sim.data.qpos[adr + 3 : adr + 7] = [math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)]
    mujoco.mj_forward(sim.model, sim.data)


@pytest.mark.parametrize("crossing", sorted(CROSSINGS))
def test_two_robots_on_crossing_paths_keep_a_clear_distance_and_reach_their_sources(crossing):
    # Each robot detects the source of its own primary type 7.5 m ahead and locks onto it
    # (the auction planner, target reaching); their straight paths cross.
    s0, s1, g0, g1 = CROSSINGS[crossing]
    sc = default_scenario(
        [
            "world.size=40",
            "swarm.count=2",
            "swarm.start='fixed'",
            f"swarm.positions=[[{s0[0]}, {s0[1]}], [{s1[0]}, {s1[1]}]]",
            "swarm.primary_types=[0, 1]",
            "tasks.deployment='fixed'",
            "tasks.min_separation=0.0",
            "tasks.specs=[{kind='uncorrelated', count=1, sensor_type=0, execution_time=1.0, "
            f"positions=[[{g0[0]}, {g0[1]}]]}}, {{kind='uncorrelated', count=1, sensor_type=1, "
            f"execution_time=1.0, positions=[[{g1[0]}, {g1[1]}]]}}]",
        ]
    )
    sim = Simulation(sc)
    face(sim, [math.atan2(g[1] - s[1], g[0] - s[0]) for s, g in ((s0, g0), (s1, g1))])
    gaps = []
    done = run_until_done(
        sim,
        20.0,
        tasks=2,
        watch=lambda r: gaps.append(np.linalg.norm(r.state.position[0] - r.state.position[1])),
    )
    assert done is not None, "both sources should be reached within 20 s"
    assert min(gaps) > CLEARANCE
    assert sim.backend.collisions.sum() == 0
    assert min(gaps) < 4.0  # they did meet: separation acted inside RSDSR, not a far detour


# --- §6.2, Tables 8-9: adaptive against heuristic wander --------------------------------------


def wall_hits(xy: np.ndarray, yaw: float, size: float, rays: int, reach: float) -> np.ndarray:
    """Obstacle-sensor hits (k, 3) of a ``rays``-ray fan from ``xy`` on the region boundary."""
    ang = yaw + np.linspace(-np.pi, np.pi, rays, endpoint=False)
    d = np.stack([np.cos(ang), np.sin(ang)], axis=1)
    with np.errstate(divide="ignore"):
        t = np.where(d > 0, (size - xy) / d, np.where(d < 0, -xy / d, np.inf)).min(axis=1)
    hit = t < reach
    return np.column_stack([xy + d[hit] * t[hit, None], np.zeros(int(hit.sum()))])


def time_to_95_percent(overrides, seed: int, cap: float) -> float:
    """Time (s) one robot starting at the centre of the empty 100 × 100 m region takes to
    visit 95 % of the coverage-map cells (§6.2, cells 2ρ·PSR); ``cap`` if it has not by then.

    The brain drives the thesis's kinematic point robot (§5.1): the wheel command becomes an
    exact unicycle move each 10 Hz tick, and the obstacle sensor sees only the boundary."""
    sc = default_scenario(["swarm.count=1", "tasks.specs=[]", *overrides])
    drive = DiffDriveParams(max_speed=sc.swarm.max_speed)
    brain = Brain(0, sc, drive, np.random.default_rng(seed))
    meter = CoverageMeter(coverage_grid(sc.world.size, sc.sensors.psr, sc.maps.rho), 1)
    size, dt = sc.world.size, 1.0 / sc.run.control_hz
    xy, yaw, v, wheels = np.full(2, size / 2), 0.0, 0.0, np.zeros(2)
    for k in range(int(round(cap / dt))):
        heading = np.array([math.cos(yaw), math.sin(yaw), 0.0])
        out = brain.step(
            Perception(
                0,
                k * dt,
                np.array([xy[0], xy[1], 0.0]),
                yaw,
                heading,
                v * heading,
                UP,
                0,
                True,
                obstacle_points=wall_hits(xy, yaw, size, sc.sensors.obstacle_rays, sc.sensors.odsr),
                wheel_speeds=wheels,
            ),
            (),
        )
        wheels = np.array([out.wheels.left, out.wheels.right])
        v = drive.wheel_radius * wheels.mean()
        yaw += drive.wheel_radius * (wheels[1] - wheels[0]) / drive.track_width * dt
        xy = np.clip(xy + v * dt * np.array([math.cos(yaw), math.sin(yaw)]), 0.0, size)
        meter.update(xy[None])
        if meter.team() >= 0.95:
            return (k + 1) * dt
    return cap


def test_adaptive_wander_covers_95_percent_of_the_region_faster_than_heuristic_wander():
    # Table 9 (adaptive, TO_cov = 200 s): mean 500.6 s; Table 8 (heuristic): 704.3 s, so
    # adaptive wander took 29 % less. Heuristic runs are cut at 900 s (Table 7: 100 % by then);
    # a cut run counts 900 s, which makes the heuristic mean used here a lower bound.
    seeds = range(3)
    adaptive = [time_to_95_percent(["maps.coverage_timeout=200.0"], s, 1000.0) for s in seeds]
    heuristic = [
        time_to_95_percent(['behaviors.disabled=["adaptive_wander"]'], s, 900.0) for s in seeds
    ]
    assert max(adaptive) < 1000.0  # every adaptive run got there
    assert np.mean(adaptive) < 0.85 * np.mean(heuristic)
    assert 350.0 < np.mean(adaptive) < 650.0  # Table 9: 500.6 ± 114.3 s


# --- obstacle avoidance at full speed with ODSR 5 m ---------------------------------------------

APPROACHES = {  # name: (obstacle items, start, allocated goal behind the obstacle)
    "wall_head_on": (
        "[{shape='box', position=[20.0, 20.0], size=[1.0, 16.0]}]",
        (5.0, 20.0),
        (34.0, 20.0),
    ),
    "wall_at_45_degrees": (
        "[{shape='box', position=[20.0, 20.0], size=[1.0, 16.0]}]",
        (5.0, 9.0),
        (34.0, 34.0),
    ),
    "thin_pillar_head_on": (
        "[{shape='cylinder', position=[20.0, 20.0], size=[1.0, 1.0]}]",
        (5.0, 20.0),
        (34.0, 20.0),
    ),
}


@pytest.mark.parametrize("strategy", ["hybrid", "subsumption"])
@pytest.mark.parametrize("approach", sorted(APPROACHES))
def test_robot_at_full_speed_keeps_its_chassis_off_the_obstacle_ahead(approach, strategy):
    # The allocated goal behind the obstacle pulls with F2 = 20, which commands 2.5 m/s; the
    # obstacle sensor (ODSR 5 m, 32 rays) sees the obstacle ~4 m before the chassis would touch.
    items, start, goal = APPROACHES[approach]
    extra = [f"controller.strategy='{strategy}'"]
    sc = default_scenario(one_task_world(40.0, start, goal, items, extra=extra))
    assert sc.sensors.odsr == 5.0 and sc.swarm.max_speed == 2.5
    sim = Simulation(sc, controller_factory=allocated(goal))
    face(sim, [math.atan2(goal[1] - start[1], goal[0] - start[0])])
    peak, closest = [0.0], [np.inf]
    obstacle = sim.world.obstacles[:1]  # the walls follow it

    def watch(record):
        if not len(record.perceptions[0].obstacle_points):
            peak[0] = max(peak[0], float(np.linalg.norm(record.state.velocity[0, :2])))
        closest[0] = min(closest[0], clearance(obstacle, record.state.position))

    run_until_done(sim, 25.0, watch=watch)
    assert peak[0] > 2.4  # it came at full speed
    assert closest[0] < 3.0  # and met the obstacle inside the repulsive field (4 m)
    assert sim.backend.collisions[0] == 0
    assert closest[0] > 0.4  # m between the chassis corner circle and the obstacle


# --- the three coordination strategies (§5.3) ---------------------------------------------------


@pytest.mark.parametrize("strategy", ["hybrid", "subsumption", "motor_schema"])
def test_each_coordination_strategy_runs_a_team_in_physics(strategy):
    # Three robots with the auction planner, two uncorrelated tasks kept at constant density,
    # a box and a cup among boundary walls, 40 s.
    sc = default_scenario(
        [
            "world.size=40",
            "swarm.count=3",
            "run.seed=0",
            f"controller.strategy='{strategy}'",
            "world.obstacles.items=[{shape='rectangular', position=[14.0, 26.0], size=[6.0, 6.0]},"
            " {shape='concave', position=[27.0, 13.0], size=[8.0, 8.0], yaw=90.0}]",
            "tasks.specs=[{kind='uncorrelated', count=2, execution_time=5.0}]",
        ]
    )
    sim = Simulation(sc)
    most_at_once = 0
    for _ in range(400):
        record = sim.step()
        for out in record.outputs:
            assert np.all(np.isfinite(out.force))
            total = sum(out.behavior_forces.values(), np.zeros(3))
            np.testing.assert_allclose(total, out.force, atol=1e-9)
            acting = [n for n, f in out.behavior_forces.items() if n != "physical_situation"]
            most_at_once = max(most_at_once, len(acting))
    assert sim.backend.collisions.sum() == 0
    assert sim.distance.min() > 15.0  # every robot got about (at most 2.5 m/s for 40 s)
    assert clearance(sim.world.obstacles, sim.backend.state().position) > 0.0
    if strategy == "subsumption":
        assert most_at_once == 1  # one behavior at a time
    else:
        assert most_at_once >= 3  # behaviors act together (e.g. avoidance + separation + wander)
    if strategy == "hybrid":
        assert sim.tasks.summary()["completed_tasks"] >= 1


# --- issue: the repulsive field and the sensor's ray count --------------------------------------


def test_wall_repulsion_does_not_grow_with_the_obstacle_sensor_ray_count():
    # A robot 2 m from the boundary wall; the obstacle sensor fan has 16 ... 128 rays.
    magnitudes = {}
    for rays in (16, 32, 64, 128):
        sc = default_scenario(
            one_task_world(
                40.0,
                (20.0, 2.0),
                (20.0, 30.0),
                "[]",
                extra=[f"sensors.obstacle_rays={rays}", "sensors.noise=0.0"],
            )
        )
        sim = Simulation(sc)
        perception = sim.detect(sim.backend.state())[0]
        avoid = sim.controllers[0].behaviors["obstacle_avoidance"]
        out = avoid.respond(Stimulus(perception))
        force = out.force
        assert force[1] > 0 and abs(force[0]) < 0.05 * force[1]  # straight away from the wall
        magnitudes[rays] = float(np.linalg.norm(force))
        # the wall is one obstacle: eq. (1) at its nearest particle (the sensor's 2 m less the
        # chassis offset), plus a tangential push along it that cancels for a robot facing it
        assert magnitudes[rays] == pytest.approx(avoid.repulsive.at(out.info["nearest"]), 0.05)
    for rays, magnitude in magnitudes.items():
        assert abs(magnitude / magnitudes[32] - 1.0) < 0.15, (rays, magnitudes)
