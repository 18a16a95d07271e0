"""The per-robot brain, run on a pure-kinematic point-robot harness (no MuJoCo).

The harness integrates unicycle kinematics from the brain's wheel commands, casts the
obstacle-sensor fan against the region walls and axis-aligned boxes analytically, and reports
targets within the primary sensor range. It is the thesis's own kinematic setting (§5.3) and
fast enough to compare wander strategies over seeds.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence

import numpy as np
import pytest

from controllers.behaviors.base import Answers
from controllers.brain import Brain
from controllers.brain_pass import goal_status, plan_all
from controllers.coordination import raw_responses
from controllers.coordination_pass import perceived, perception_groups
from controllers.coverage import CoverageMeter
from controllers.fields import ordered
from controllers.lowlevel import DiffDriveParams
from controllers.maps import coverage_grid
from mjswarm.perceptions import Perceptions
from mjswarm.scenario import default_scenario
from mjswarm.types import (
    Perception,
    PlannerOutput,
    RobotDetections,
    TargetDetection,
    TaskKind,
)

UP = np.array([0.0, 0.0, 1.0])
Box = tuple[float, float, float, float]


def ray_hits(
    origin: np.ndarray, size: float, boxes: Sequence[Box], n_rays: int, max_range: float
) -> np.ndarray:
    """Hit points (k, 3) of an ``n_rays`` fan from ``origin`` (2,) on the walls and boxes."""
    ang = np.linspace(0.0, 2.0 * np.pi, n_rays, endpoint=False)
    d = np.stack([np.cos(ang), np.sin(ang)], axis=1)
    with np.errstate(divide="ignore", invalid="ignore"):
        far = np.where(d > 0, (size - origin) / d, np.where(d < 0, -origin / d, np.inf))
        t = far.min(axis=1)
        for x0, y0, x1, y1 in boxes:
            t1 = (np.array([x0, y0]) - origin) / d
            t2 = (np.array([x1, y1]) - origin) / d
            tmin = np.nanmax(np.minimum(t1, t2), axis=1)
            tmax = np.nanmin(np.maximum(t1, t2), axis=1)
            t = np.minimum(
                t, np.where(tmax >= np.maximum(tmin, 0.0), np.maximum(tmin, 0.0), np.inf)
            )
    hit = t <= max_range
    pts = origin + d[hit] * t[hit, None]
    return np.concatenate([pts, np.zeros((len(pts), 1))], axis=1)


def target_at(xy: Sequence[float], task_id: int = 1) -> Callable[[float, np.ndarray], tuple]:
    """A target source at ``xy`` seen within the primary sensor range (10 m)."""
    pos = np.array([xy[0], xy[1], 0.0])

    def seen(t: float, p: np.ndarray) -> tuple:
        d = float(np.linalg.norm(pos - p))
        return (
            ()
            if d > 10.0
            else (
                TargetDetection(
                    task_id, task_id, TaskKind.UNCORRELATED, 0, 1, 10.0, 0, True, pos.copy(), d
                ),
            )
        )

    return seen


def run(
    scenario, starts, duration, seed, boxes=(), targets=None, planners=None, callback=None, yaw0=0.0
):
    """Move ``len(starts)`` robots for ``duration`` s; returns positions (n, 3) and the brains."""
    drive = DiffDriveParams(max_speed=scenario.swarm.max_speed)
    n = len(starts)
    brains = [
        Brain(
            i, scenario, drive, np.random.default_rng(s), None if planners is None else planners[i]
        )
        for i, s in enumerate(np.random.SeedSequence(seed).spawn(n))
    ]
    pos = np.array([[x, y, 0.0] for x, y in starts], dtype=float)
    yaw = np.full(n, yaw0)
    vel = np.zeros((n, 3))
    wheels = np.zeros((n, 2))
    dt = 1.0 / scenario.run.control_hz
    size, sens = scenario.world.size, scenario.sensors
    for k in range(int(round(duration / dt))):
        t = k * dt
        outs = []
        for i in range(n):
            gap = np.linalg.norm(pos - pos[i], axis=1)
            robots = RobotDetections.of(
                *(
                    (j, pos[j].copy(), float(gap[j]))
                    for j in range(n)
                    if j != i and gap[j] <= sens.rsdsr
                )
            )
            per = Perception(
                robot_id=i,
                time=t,
                position=pos[i].copy(),
                yaw=float(yaw[i]),
                heading=np.array([math.cos(yaw[i]), math.sin(yaw[i]), 0.0]),
                velocity=vel[i].copy(),
                terrain_normal=UP,
                primary_type=0,
                has_comm_unit=True,
                targets=targets(t, pos[i]) if targets else (),
                robots=robots,
                obstacle_points=ray_hits(pos[i, :2], size, boxes, sens.obstacle_rays, sens.odsr),
                wheel_speeds=wheels[i].copy(),
            )
            outs.append(brains[i].step(per, ()))
        for i, o in enumerate(outs):
            v = drive.wheel_radius * (o.wheels.left + o.wheels.right) / 2
            w = drive.wheel_radius * (o.wheels.right - o.wheels.left) / drive.track_width
            yaw[i] += w * dt
            vel[i] = v * np.array([math.cos(yaw[i]), math.sin(yaw[i]), 0.0])
            pos[i] += vel[i] * dt
            pos[i, :2] = np.clip(pos[i, :2], 0.0, size)
            wheels[i] = (o.wheels.left, o.wheels.right)
        if callback:
            callback(t + dt, pos, outs)
    return pos, brains


class Scripted:
    """A planner that returns a fixed output and records the coverage it is given."""

    def __init__(self, output: PlannerOutput) -> None:
        self.output = output
        self.coverage: list[float] = []

    def observe(self, perception, coverage):
        self.coverage.append(coverage)

    def step(self, perception, inbox, blocked=False):
        return self.output


CENTRE5 = [(48.0, 48.0), (50.0, 48.0), (52.0, 48.0), (49.0, 50.0), (51.0, 50.0)]


@pytest.mark.parametrize("strategy", ["hybrid", "subsumption", "motor_schema"])
def test_all_three_strategies_run_a_team_that_spreads_and_stays_clear_of_the_walls(strategy):
    sc = default_scenario([f"controller.strategy='{strategy}'"])
    seen: dict[str, float] = {}
    nearest_wall = [np.inf]

    def check(t, pos, outs):
        for o in outs:
            assert np.all(np.isfinite(o.force))
            np.testing.assert_allclose(
                sum(o.behavior_forces.values(), np.zeros(3)), o.force, atol=1e-9
            )
            for k, v in o.activity.items():
                seen[k] = max(seen.get(k, 0.0), v)
        nearest_wall[0] = min(
            nearest_wall[0], float(np.min(np.minimum(pos[:, :2], 100.0 - pos[:, :2])))
        )

    pos, _ = run(sc, CENTRE5, 40.0, seed=1, callback=check)
    spread = np.linalg.norm(pos[:, None, :2] - pos[None, :, :2], axis=2)
    assert spread[np.triu_indices(5, 1)].min() > 2.5  # the team spread out from 2 m spacing
    assert nearest_wall[0] > 0.5
    assert (
        seen["robot_separation"] == 1.0
        and seen["heuristic_wander"] + seen["adaptive_wander"] >= 1.0
    )
    assert {
        "evaluator1",
        "evaluator2",
        "evaluator3",
        "physical_situation",
        "state_evaluation",
    } <= set(seen)


def test_same_seed_gives_an_identical_run_and_another_seed_does_not():
    sc = default_scenario()
    a, _ = run(sc, CENTRE5[:2], 20.0, seed=7)
    b, _ = run(sc, CENTRE5[:2], 20.0, seed=7)
    c, _ = run(sc, CENTRE5[:2], 20.0, seed=8)
    np.testing.assert_array_equal(a, b)
    assert np.abs(a - c).max() > 1.0


def test_adaptive_wander_covers_more_than_heuristic_wander_on_an_empty_region():
    # §6.2: adaptive wander (TO_cov = 200 s, Table 9) beats heuristic wander (Table 8)
    def mean_coverage(overrides):
        sc = default_scenario(overrides)
        grid = coverage_grid(sc.world.size, sc.sensors.psr, sc.maps.rho)
        values = []
        for seed in range(4):
            meter = CoverageMeter(grid, 1)
            run(sc, [(50.0, 50.0)], 250.0, seed, callback=lambda t, p, o, m=meter: m.update(p))
            values.append(meter.team())
        return float(np.mean(values))

    adaptive = mean_coverage(["maps.coverage_timeout=200"])
    heuristic = mean_coverage(['behaviors.disabled=["adaptive_wander"]'])
    assert adaptive > heuristic + 0.05
    assert 0.5 < heuristic < 0.8  # Table 7: 56 % at 200 s, 77 % at 300 s


def test_brain_without_planner_reaches_the_nearest_detected_target():
    closest = [np.inf]

    def track(t, pos, outs):
        closest[0] = min(closest[0], float(np.linalg.norm(pos[0, :2] - [56.0, 53.0])))

    run(
        default_scenario(),
        [(50.0, 50.0)],
        8.0,
        seed=0,
        targets=target_at((56.0, 53.0)),
        callback=track,
    )
    assert closest[0] < 0.2


def test_robots_crossing_paths_keep_apart():
    # Figs 51-52: two robots heading for targets behind each other pass at a clear distance
    goals = [np.array([53.0, 50.0, 0.0]), np.array([47.0, 50.2, 0.0])]
    planners = [Scripted(PlannerOutput(goal=g, goal_kind="target")) for g in goals]
    gaps, final = [], []

    def track(t, pos, outs):
        gaps.append(float(np.linalg.norm(pos[0, :2] - pos[1, :2])))
        final[:] = [float(np.linalg.norm(pos[i] - goals[i])) for i in range(2)]

    run(
        default_scenario(),
        [(46.0, 50.0), (54.0, 50.2)],
        15.0,
        seed=0,
        planners=planners,
        callback=track,
    )
    assert min(gaps) > 1.5
    assert max(final) < 0.5  # both got through


def test_wandering_robot_keeps_out_of_obstacles():
    boxes = [(30.0, 30.0, 40.0, 70.0), (60.0, 45.0, 64.0, 55.0), (45.0, 75.0, 70.0, 78.0)]
    inside = [0]

    def check(t, pos, outs):
        for x0, y0, x1, y1 in boxes:
            inside[0] += int(
                np.sum((pos[:, 0] > x0) & (pos[:, 0] < x1) & (pos[:, 1] > y0) & (pos[:, 1] < y1))
            )

    run(
        default_scenario(), [(50.0, 50.0), (20.0, 20.0)], 120.0, seed=3, boxes=boxes, callback=check
    )
    assert inside[0] == 0


def _perception(t=0.0, xy=(50.0, 50.0), **kw) -> Perception:
    base = dict(
        robot_id=0,
        time=t,
        position=np.array([xy[0], xy[1], 0.0]),
        yaw=0.0,
        heading=np.array([1.0, 0.0, 0.0]),
        velocity=np.zeros(3),
        terrain_normal=UP,
        primary_type=0,
        has_comm_unit=True,
    )
    return Perception(**(base | kw))


def _brain(planner=None, overrides=()) -> Brain:
    return Brain(
        0, default_scenario(list(overrides)), DiffDriveParams(), np.random.default_rng(0), planner
    )


def test_planner_communication_goal_drives_the_communication_behavior():
    planner = Scripted(
        PlannerOutput(
            goal=np.array([50.0, 80.0, 0.0]),
            goal_kind="communication",
            role="worker",
            engaged_task=None,
            outbox=("hello",),
            fitness={"coverage": 2.5},
        )
    )
    out = _brain(planner).step(_perception(), ())
    assert out.activity["communication"] == 1.0 and out.activity["target_reaching"] == 0.0
    assert out.activity["evaluator2"] == 2.0
    assert out.force[1] > 0 and abs(out.force[0]) < 1e-9
    assert out.role == "worker" and out.outbox == ("hello",) and out.fitness == {"coverage": 2.5}


def test_planner_target_goal_feeds_target_reaching_and_ignores_other_detections():
    planner = Scripted(PlannerOutput(goal=np.array([55.0, 50.0, 0.0]), goal_kind="target"))
    decoy = target_at((50.0, 47.0), task_id=9)(0.0, np.array([50.0, 50.0, 0.0]))
    out = _brain(planner).step(_perception(targets=decoy), ())
    assert out.activity["target_reaching"] == 1.0
    assert out.force[0] > 0 and abs(out.force[1]) < 1e-9


def test_hold_stops_the_wheels_at_the_task():
    planner = Scripted(
        PlannerOutput(
            goal=np.array([50.5, 50.0, 0.0]),
            goal_kind="target",
            hold=True,
            engaged_task=4,
            role="manager",
        )
    )
    out = _brain(planner).step(_perception(), ())
    assert (out.wheels.left, out.wheels.right) == (0.0, 0.0)
    assert (
        out.engaged_task == 4 and out.role == "manager" and out.activity["state_evaluation"] == 1.0
    )


def test_a_suppressed_behavior_gets_no_input_and_answers_nothing():
    planner = Scripted(PlannerOutput(goal=np.array([55.0, 50.0, 0.0]), goal_kind="target"))
    brain = _brain(planner)
    p = _perception()
    (planned,) = plan_all([brain], [p], [()], [0.0], [False])
    one = Perceptions.of([p])  # a batch of one
    answers = perceived(perception_groups([brain]), one, one.rows(None), [planned])
    assert not answers["environment_monitor"][0].triggered  # open ground
    target = answers["target_reaching"]
    assert target[0].triggered and target[0].info["distance"] == pytest.approx(5.0)
    quiet = np.zeros((6, 1), dtype=bool)
    quiet[3] = True  # the pass blanks a suppressed behavior's row
    columns = [Answers.quiet(1)] * 3 + [target] + [Answers.quiet(1)] * 2
    for q, on in ((quiet, False), (None, True)):
        raw = raw_responses(columns, q)
        assert raw.triggered[3, 0] == on and np.any(raw.force[3, 0]) == on
        assert (raw.distance[3, 0] == math.inf) != on  # no goal distance when blank


def test_planner_gets_the_coverage_of_the_last_80_seconds():
    planner = Scripted(PlannerOutput())
    brain = _brain(planner)
    # visit 3 cells (16 m) at t = 0, 10, 20 s, then stay in the third cell
    path = [
        (0.0, (8.0, 8.0)),
        (10.0, (24.0, 8.0)),
        (20.0, (40.0, 8.0)),
        (85.0, (40.0, 8.0)),
        (95.0, (40.0, 8.0)),
    ]
    for t, xy in path:
        brain.step(_perception(t=t, xy=xy), ())
    np.testing.assert_allclose(planner.coverage, [1 / 49, 2 / 49, 3 / 49, 2 / 49, 1 / 49])
    assert brain.memory()["coverage"][0] == 5


def test_a_robot_that_cannot_move_is_stuck_loses_target_reaching_and_gets_noise():
    brain = _brain()
    seen = target_at((55.0, 50.0))(0.0, np.array([50.0, 50.0, 0.0]))
    outs = [
        brain.step(_perception(t=0.1 * k, targets=seen, wheel_speeds=np.array([25.0, 25.0])), ())
        for k in range(60)
    ]
    assert (
        outs[40].activity["target_reaching"] == 1.0
        and outs[40].activity["physical_situation"] == 0.0
    )
    stuck = outs[55]
    assert stuck.activity["physical_situation"] == 2.0  # wheels turning, robot not moving
    assert stuck.activity["target_reaching"] == 0.0 and stuck.activity["heuristic_wander"] == 1.0
    noise = stuck.behavior_forces["physical_situation"]
    assert np.all(np.abs(noise) <= 10.0) and np.any(noise)


def test_goal_status_is_at_a_goal_inside_r1_and_says_whether_the_goal_pulls():
    fields = _brain().fields
    target, comm = fields["target_reaching"], fields["communication"]
    # Table 1 as printed: nothing beyond x3 = 8 m
    printed = ordered(target.f1, target.f2, 0.0, target.x1, target.x2, target.x3)
    pos = np.array([50.0, 50.0, 0.0])
    goals = pos + np.array(
        [
            [1.0, 0.0, 0.0],  # inside x1 = 2 m of target reaching
            [20.0, 0.0, 0.0],  # beyond its x3 = 8 m: no pull where F3 = 0
            [0.0, 30.0, 0.0],  # inside communication's x3 = 48 m
            [0.0, 1.0, 0.0],  # inside communication's x1 = 2 m
        ]
    )
    used = [target, printed, comm, comm]
    at, pulls = goal_status(np.tile(pos, (4, 1)), goals, used)
    assert at == [True, False, False, True]
    assert pulls == [True, False, True, True]
    assert goal_status(pos[None], goals[1:2], [target])[1] == [True]  # F3 = F2 = 20 pulls
    # each robot's status is its own: alone (a pass of one) it is the same
    for j, field in enumerate(used):
        alone = goal_status(pos[None], goals[j : j + 1], [field])
        assert (alone[0][0], alone[1][0]) == (at[j], pulls[j])
