"""Evaluators 1-3, the state evaluation's lines and the three coordination strategies
(thesis §3.2.1.1, §3.2.2.8, §5.3), for one robot and for many at once."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from controllers.behaviors.base import ZERO3, Answers, BehaviorOutput
from controllers.behaviors.physical_situation import GOAL_MINIMUM, LOCAL_MINIMUM, NOT_STUCK
from controllers.behaviors.state_evaluation import UNITS, Lines, bus_lines, unit_mask
from controllers.coordination import (
    ACTIVITY,
    ADAPTIVE,
    COMMUNICATION,
    HEURISTIC,
    MONITOR,
    OBSTACLE,
    SENSED,
    SEPARATION,
    TARGET,
    Coordination,
    SwarmCoordination,
    raw_responses,
)
from controllers.evaluators import (
    COMMUNICATION_WINS,
    NONE,
    TARGET_WINS,
    evaluator2,
    evaluator3,
    goal_spared,
    paths_clear,
)
from controllers.lowlevel import DiffDriveParams, command_from_force, twist_towards
from controllers.swarm import Swarm
from mjswarm.bench import bench_scenario
from mjswarm.sim import Simulation
from mjswarm.types import Perception


def out(x=0.0, y=0.0, triggered=True, **info) -> BehaviorOutput:
    return BehaviorOutput(np.array([x, y, 0.0]), triggered, info)


OFF = BehaviorOutput()


def perception(obstacle_points=None) -> Perception:
    """A robot at the origin on flat ground, facing +x."""
    p = Perception(
        0,
        0.0,
        np.zeros(3),
        0.0,
        np.array([1.0, 0.0, 0.0]),
        np.zeros(3),
        np.array([0.0, 0.0, 1.0]),
        0,
        True,
    )
    if obstacle_points is None:
        return p
    return dataclasses.replace(p, obstacle_points=np.asarray(obstacle_points, dtype=float))


def lines(k=1, suppress=(), inhibit=(), reset=()) -> Lines:
    """The same bus lines for k robots, by behavior name."""
    return Lines(*(np.tile(unit_mask(names), (k, 1)) for names in (suppress, inhibit, reset)))


def tick(
    c: SwarmCoordination,
    robots: list[dict[str, BehaviorOutput]],
    line: Lines | None = None,
    noise=None,
    rows=None,
    perceptions=None,
    goals=None,
) -> tuple[Coordination, np.ndarray]:
    """One coordinated tick of ``robots`` (each: behavior name → its response; heuristic
    wander answers its response where the coordination lets it run): the result and the
    heuristic-wander requests (-1 not run, 0 run, 1 run afresh)."""
    k = len(robots)
    rows = np.arange(k) if rows is None else np.asarray(rows)
    raw = raw_responses([[r.get(n, OFF) for r in robots] for n in SENSED])
    request = c.begin(
        rows,
        lines(k) if line is None else line,
        raw,
        perceptions or [perception()] * k,
        goals or [(None, None)] * k,
    )
    answers = Answers.of(
        [
            r.get(HEURISTIC, OFF) if q >= 0 else OFF
            for r, q in zip(robots, request.tolist(), strict=True)
        ]
    )
    return c.end(answers, None if noise is None else np.asarray(noise, dtype=float)), request


def one(c: SwarmCoordination, responses: dict[str, BehaviorOutput], **kw):
    """One robot's tick: its force, activity, behavior forces and heuristic-wander request."""
    r, request = tick(c, [responses], **kw)
    return r.force[0], r.activity()[0], r.behavior_forces()[0], int(request[0])


# --- Evaluators 2 and 3, the goal exception (arrays of robots) -------------------------------


def test_evaluator2_communication_that_won_keeps_priority_else_the_nearer_goal_wins():
    yes, no = np.array([True]), np.array([False])
    d = np.array

    def e2(tr, cm, dt, dc, previous):
        return int(evaluator2(tr, cm, d([dt]), d([dc]), d([previous]))[0])

    assert e2(yes, yes, 1.0, 30.0, COMMUNICATION_WINS) == COMMUNICATION_WINS
    assert e2(yes, yes, 1.0, 30.0, TARGET_WINS) == TARGET_WINS
    assert e2(yes, yes, 10.0, 4.0, TARGET_WINS) == COMMUNICATION_WINS
    assert e2(yes, yes, 10.0, 4.0, NONE) == COMMUNICATION_WINS
    assert e2(yes, yes, 4.0, 4.0, NONE) == TARGET_WINS  # ties: target reaching
    assert e2(yes, no, 5.0, np.inf, COMMUNICATION_WINS) == TARGET_WINS
    assert e2(no, yes, np.inf, 5.0, NONE) == COMMUNICATION_WINS
    assert e2(no, no, np.inf, np.inf, COMMUNICATION_WINS) == NONE


def test_evaluator2_decides_each_robot_of_a_pass_on_its_own():
    tr = np.array([True, True, False, True])
    cm = np.array([True, True, True, False])
    dt, dc = np.array([1.0, 10.0, np.inf, 2.0]), np.array([30.0, 4.0, 5.0, np.inf])
    previous = np.array([COMMUNICATION_WINS, TARGET_WINS, NONE, COMMUNICATION_WINS])
    expected = [COMMUNICATION_WINS, COMMUNICATION_WINS, COMMUNICATION_WINS, TARGET_WINS]
    assert evaluator2(tr, cm, dt, dc, previous).tolist() == expected


def test_evaluator3_heuristic_wander_acts_only_without_adaptive_wander_or_goal():
    adaptive = np.array([False, True, False, True])
    goal = np.array([False, False, True, True])
    assert evaluator3(adaptive, goal).tolist() == [True, False, False, False]


def test_goal_spared_runs_the_path_check_only_when_the_distances_do_not_decide():
    calls = []

    def clear(js: np.ndarray) -> np.ndarray:
        calls.extend(js.tolist())
        return np.ones(len(js), dtype=bool)

    goal = np.array([2.0, 6.0, 4.0, 1.0])
    spared = goal_spared(
        goal, np.full(4, 3.0), np.full(4, 5.0), np.array([True, True, True, False]), clear
    )
    # nearer than the obstacle; beyond the slope point; the path decides; not a candidate
    assert spared.tolist() == [True, False, True, False] and calls == [2]


# --- the state evaluation's bus lines -------------------------------------------------------


def test_state_evaluation_raises_the_lines_of_each_robot_from_its_state():
    hold = np.array([True, False, False, False, False])
    stuck = np.array([NOT_STUCK, NOT_STUCK, LOCAL_MINIMUM, GOAL_MINIMUM, NOT_STUCK])
    onset = np.array([False, False, True, True, False])
    was_holding = np.array([False, True, False, False, False])
    got = bus_lines(hold, stuck, onset, was_holding, unit_mask([ADAPTIVE]))
    assert got.names("suppress", 0) == {TARGET, COMMUNICATION, ADAPTIVE, HEURISTIC}
    assert got.names("inhibit", 0) == {ADAPTIVE} == got.names("inhibit", 1)
    assert got.names("reset", 1) == {ADAPTIVE, HEURISTIC}  # the hold ended
    assert not got.names("suppress", 1) and not got.names("reset", 0)
    assert got.names("inhibit", 2) == {TARGET, COMMUNICATION, ADAPTIVE}  # stuck
    assert got.names("inhibit", 3) == {TARGET, COMMUNICATION, ADAPTIVE}  # goal minimum …
    assert got.names("reset", 2) == got.names("reset", 3) == {ADAPTIVE, HEURISTIC}
    free = bus_lines(hold[3:4], stuck[3:4], onset[3:4], was_holding[3:4], unit_mask(()))
    assert free.names("inhibit") == {TARGET, COMMUNICATION}  # … where adaptive wander may act
    assert not any(got.names(line, 4) - {ADAPTIVE} for line in ("suppress", "inhibit", "reset"))


def test_the_coordination_remembers_whether_each_robot_held():
    c = SwarmCoordination(2)
    no = np.zeros(2, dtype=bool)
    c.lines(np.arange(2), np.array([True, False]), np.zeros(2, dtype=int), no)
    released = c.lines(np.arange(2), no, np.zeros(2, dtype=int), no)
    assert released.names("reset", 0) == {ADAPTIVE, HEURISTIC}
    assert not released.names("reset", 1)


# --- strategies on constructed behavior outputs ---------------------------------------------


FORCES = {
    OBSTACLE: out(-5.0, 0.0, nearest=2.0),
    MONITOR: out(0.0, -1.0, nearest=3.0),
    SEPARATION: out(0.0, 3.0),
    TARGET: out(20.0, 0.0, distance=6.0),
    COMMUNICATION: out(0.0, 20.0, distance=20.0),
    ADAPTIVE: out(40.0, 0.0),
    HEURISTIC: out(0.0, 40.0),
}


def test_hybrid_obstacle_avoidance_inhibits_goals_and_adaptive_wander_but_not_heuristic_wander():
    force, activity, forces, _ = one(SwarmCoordination(1, "hybrid"), FORCES)
    assert activity[OBSTACLE] == activity[MONITOR] == activity[SEPARATION] == 1.0
    assert activity[TARGET] == activity[COMMUNICATION] == activity[ADAPTIVE] == 0.0
    assert activity[HEURISTIC] == 1.0 and activity["evaluator1"] == 1.0
    np.testing.assert_allclose(force, [-5.0, -1.0 + 3.0 + 40.0, 0.0])
    np.testing.assert_allclose(sum(forces.values()), force)


def test_hybrid_without_obstacles_pursues_the_evaluator2_winner_and_suppresses_both_wanders():
    f = FORCES | {OBSTACLE: OFF, MONITOR: OFF}
    force, activity, _, request = one(SwarmCoordination(1, "hybrid"), f)
    assert activity["evaluator2"] == 1.0  # target reaching (6 m) beats communication (20 m)
    assert activity[TARGET] == 1.0 and activity[COMMUNICATION] == 0.0
    assert activity[ADAPTIVE] == activity[HEURISTIC] == 0.0 and request == -1
    np.testing.assert_allclose(force, [20.0, 3.0, 0.0])  # target + separation


def test_hybrid_communication_keeps_the_lead_once_it_won():
    c = SwarmCoordination(1, "hybrid")
    f = FORCES | {OBSTACLE: OFF, MONITOR: OFF, TARGET: OFF}
    assert one(c, f)[1]["evaluator2"] == 2.0
    _, activity, _, _ = one(c, f | {TARGET: out(20.0, 0.0, distance=1.0)})  # a nearer target
    assert activity["evaluator2"] == 2.0 and activity[COMMUNICATION] == 1.0


def test_hybrid_adaptive_wander_excludes_heuristic_wander_and_failure_hands_over():
    c = SwarmCoordination(1, "hybrid")
    f = {ADAPTIVE: out(40.0, 0.0), HEURISTIC: out(0.0, 40.0)}
    force, activity, _, request = one(c, f)
    assert activity[ADAPTIVE] == 1.0 and activity[HEURISTIC] == 0.0 and request == -1
    np.testing.assert_allclose(force, [40.0, 0.0, 0.0])
    _, activity, _, request = one(c, f | {ADAPTIVE: OFF})  # no wander point found
    assert activity[HEURISTIC] == 1.0 and activity["evaluator3"] == 1.0
    assert request == 1  # a fresh heuristic wander starts …
    assert one(c, f | {ADAPTIVE: OFF})[3] == 0  # … and continues
    assert one(c, f | {ADAPTIVE: OFF}, line=lines(reset=[HEURISTIC]))[3] == 1  # reset line


def test_state_evaluation_lines_act_in_the_hybrid_strategy():
    c = SwarmCoordination(1, "hybrid")
    f = FORCES | {OBSTACLE: OFF, MONITOR: OFF}
    stuck = lines(inhibit=[TARGET, COMMUNICATION, ADAPTIVE])
    force, activity, forces, _ = one(c, f, line=stuck, noise=[[1.0, -2.0, 0.5]])
    assert activity[TARGET] == 0.0 and activity[HEURISTIC] == 1.0
    np.testing.assert_allclose(force, [1.0, 3.0 + 40.0 - 2.0, 0.5])
    np.testing.assert_allclose(forces["physical_situation"], [1.0, -2.0, 0.5])
    held = lines(suppress=[TARGET, COMMUNICATION, ADAPTIVE, HEURISTIC])
    # a suppressed behavior answers nothing (the brain blanks its input)
    quiet = f | {TARGET: OFF, COMMUNICATION: OFF, ADAPTIVE: OFF}
    force, _, _, request = one(c, quiet, line=held)
    np.testing.assert_allclose(force, [0.0, 3.0, 0.0])  # only robot separation left
    assert request == -1


def test_subsumption_outputs_the_single_highest_priority_active_behavior():
    force, activity, _, request = one(SwarmCoordination(1, "subsumption"), FORCES)
    np.testing.assert_allclose(force, FORCES[OBSTACLE].force)
    assert [n for n, v in activity.items() if v and n in UNITS] == [OBSTACLE]
    assert activity["evaluator1"] == 0.0 and request == -1
    low = FORCES | {OBSTACLE: OFF, MONITOR: OFF, SEPARATION: OFF}
    force, activity, _, _ = one(SwarmCoordination(1, "subsumption"), low)
    np.testing.assert_allclose(force, FORCES[COMMUNICATION].force)  # before target reaching
    inhibited = one(SwarmCoordination(1, "subsumption"), low, line=lines(inhibit=[COMMUNICATION]))
    np.testing.assert_allclose(inhibited[0], FORCES[TARGET].force)
    alone = one(SwarmCoordination(1, "subsumption"), {HEURISTIC: out(0.0, 40.0)})
    np.testing.assert_allclose(alone[0], [0.0, 40.0, 0.0])
    assert alone[1][HEURISTIC] == 1.0 and alone[3] == 1


def test_motor_schema_sums_every_active_behavior():
    c = SwarmCoordination(1, "motor_schema")
    force, activity, _, _ = one(c, FORCES)
    np.testing.assert_allclose(force, sum(o.force for o in FORCES.values()))
    assert all(activity[n] == 1.0 for n in UNITS)
    force, _, _, _ = one(c, FORCES, line=lines(inhibit=[ADAPTIVE]))
    np.testing.assert_allclose(
        force, sum(o.force for o in FORCES.values()) - FORCES[ADAPTIVE].force
    )


def test_unknown_strategy_and_behaviors_are_rejected():
    with pytest.raises(ValueError, match="strategy"):
        SwarmCoordination(1, "vote")
    with pytest.raises(ValueError, match="flying"):
        SwarmCoordination(1, disabled=["flying"])
    with pytest.raises(ValueError, match="columns"):
        raw_responses([[OFF]] * 3)


def test_result_lists_every_behavior_then_the_evaluators_and_only_active_forces():
    c = SwarmCoordination(1, "hybrid")
    force, activity, forces, _ = one(c, FORCES | {MONITOR: OFF}, noise=[[0.0, 0.0, 0.0]])
    assert list(activity) == list(ACTIVITY) == [*UNITS, "evaluator1", "evaluator2", "evaluator3"]
    assert all(type(v) is float for v in activity.values())
    assert list(forces) == [OBSTACLE, SEPARATION, HEURISTIC]  # zero noise: not listed
    noisy, _, noisy_forces, _ = one(c, FORCES | {MONITOR: OFF}, noise=[[0.0, 0.5, 0.0]])
    np.testing.assert_array_equal(noisy_forces["physical_situation"], [0.0, 0.5, 0.0])
    np.testing.assert_allclose(noisy, force + [0.0, 0.5, 0.0])


# --- final response to wheel speeds (controllers.lowlevel) -----------------------------------


def _facing_x() -> Perception:
    """A robot at the origin on flat ground, facing +x."""
    return perception()


def test_turn_rate_is_clipped_and_speed_falls_with_the_heading_error():
    drive = DiffDriveParams(max_turn_rate=3.0, heading_gain=4.0)
    v, omega = twist_towards(np.array([0.0, 1.0, 0.0]), 2.0, _facing_x(), drive)  # 90° left
    assert omega == 3.0 and v == pytest.approx(0.0, abs=1e-12)
    v, omega = twist_towards(np.array([1.0, -0.1, 0.0]), 2.0, _facing_x(), drive)
    err = math.atan2(-0.1, 1.0)
    assert omega == pytest.approx(4.0 * err) and v == pytest.approx(2.0 * math.cos(err))
    still = DiffDriveParams(max_turn_rate=0.0)
    assert twist_towards(np.array([0.0, -1.0, 0.0]), 1.0, _facing_x(), still)[1] == 0.0
    assert twist_towards(np.array([0.0, 0.0, 5.0]), 1.0, _facing_x(), drive) == (0.0, 0.0)


def test_wheel_command_speed_is_proportional_to_the_tangential_force():
    drive = DiffDriveParams()
    half = command_from_force(
        np.array([0.5 * drive.full_speed_force, 0.0, 7.0]), _facing_x(), drive
    )
    assert half.left == half.right == pytest.approx(0.5 * drive.max_wheel_speed)
    full = command_from_force(np.array([1e3, 0.0, 0.0]), _facing_x(), drive)
    assert full.left == pytest.approx(drive.max_wheel_speed)
    stop = command_from_force(np.zeros(3), _facing_x(), drive)
    assert (stop.left, stop.right) == (0.0, 0.0)


# --- exact force sums, robots of one pass, the goal exception's path check -------------------


@pytest.mark.parametrize("strategy", ["hybrid", "subsumption", "motor_schema"])
def test_each_robot_of_a_pass_gets_its_own_tick_bit_for_bit(strategy):
    # robots in different situations coordinated together get what each gets alone, bit for
    # bit (signed zeros included), and each keeps its own state (winner, heuristic wander)
    rng = np.random.default_rng(5)
    zeros = [np.zeros(3), -np.zeros(3), np.array([-0.0, 0.0, -0.0]), ZERO3]

    def response(name):
        if rng.random() < 0.3:
            return OFF
        f = zeros[int(rng.integers(4))] if rng.random() < 0.3 else rng.normal(0, 20, 3)
        info = {"distance": float(rng.uniform(1, 30)), "nearest": float(rng.uniform(1, 8))}
        return BehaviorOutput(f, bool(rng.random() < 0.8), info)

    k = 12
    together = SwarmCoordination(k, strategy)
    alone = [SwarmCoordination(1, strategy) for _ in range(k)]
    for _ in range(6):
        robots = [{n: response(n) for n in UNITS} for _ in range(k)]
        inhibit = rng.random((k, 7)) < 0.15
        line = Lines(np.zeros((k, 7), dtype=bool), inhibit, rng.random((k, 7)) < 0.1)
        noise = np.where(rng.random((k, 1)) < 0.3, rng.normal(0, 1, (k, 3)), 0.0)
        rows = rng.permutation(k)  # robot rows[j] is the pass's j-th: any rows, in any order
        r, request = tick(together, [robots[i] for i in rows], line, noise, rows)
        for j, i in enumerate(rows.tolist()):
            single = Lines(*(x[j : j + 1] for x in line))
            s, q = tick(alone[i], [robots[i]], single, noise[j : j + 1])
            assert r.force[j].tobytes() == s.force[0].tobytes()
            assert r.activity()[j] == s.activity()[0] and request[j] == q[0]
            got, want = r.behavior_forces()[j], s.behavior_forces()[0]
            assert list(got) == list(want)
            assert all(got[n].tobytes() == want[n].tobytes() for n in got)


def test_hybrid_force_is_the_layers_added_left_to_right():
    # (obstacle + monitor) [+ goal] + adaptive wander + separation + heuristic wander, in that
    # order, as the thesis names the layers: the IEEE sum of one robot, signed zeros included
    f = {
        OBSTACLE: out(0.1, -0.0, nearest=0.5),
        MONITOR: out(0.2, 1e-17, nearest=9.0),
        TARGET: out(1e16, -0.0, distance=0.3),
        SEPARATION: out(-1e16, 0.0),
        HEURISTIC: out(1.0, -0.0),  # Evaluator 3: not with a goal pursued
    }
    force, activity, _, _ = one(SwarmCoordination(1, "hybrid"), f)
    assert activity[TARGET] == 1.0  # the goal (0.3 m) is nearer than the obstacle (0.5 m)
    x = 0.1 + 0.2
    x += 1e16
    x += 0.0  # adaptive wander: quiet
    x += -1e16
    assert force.tolist()[0] == x == 0.0  # (0.3 + 1e16) − 1e16: another order gives 0.3
    assert math.copysign(1.0, force[2]) == 1.0


def test_paths_clear_looks_for_particles_near_each_straight_path_only():
    def clear(goal, points, pos=(0.0, 0.0, 0.0)):
        points = np.asarray(points, dtype=float).reshape(-1, 3)
        one = np.array([pos], dtype=float), np.array([goal], dtype=float)
        return bool(paths_clear(*one, np.array([len(points)]), points, 1.0)[0])

    east = (10.0, 0.0, 0.0)
    assert clear(east, [])
    assert not clear(east, [[5.0, 0.5, 0.0]])
    assert clear(east, [[5.0, 1.5, 0.0], [-2.0, 0.0, 0.0]])
    assert clear(east, [[12.0, 0.0, 0.0]])  # beyond the goal
    assert clear((0.0, -10.0, 0.0), [[0.5, -5.0, 0.0]], pos=(0.0, 0.0, 0.0)) is False
    assert clear((0.0, 0.0, 0.0), [[0.0, 0.0, 0.0]])  # a goal at the robot: nothing between
    # three robots at once, each judged by its own particles only
    got = paths_clear(
        np.zeros((3, 3)),
        np.array([east, east, (0.0, 10.0, 0.0)]),
        np.array([1, 0, 1]),
        np.array([[5.0, 0.5, 0.0], [5.0, 0.0, 0.0]]),  # robot 0's blocks, robot 2's is aside
        1.0,
    )
    assert got.tolist() == [False, True, True]


@pytest.mark.parametrize("particle_y, pursued", [(3.0, True), (0.2, False)])
def test_hybrid_goal_exception_with_clearance_spares_a_goal_with_a_clear_path(particle_y, pursued):
    # the goal (6 m) is beyond the nearest obstacle particle (2 m) but nearer than the slope
    # point (10 m): it is pursued only when no particle lies within 1 m of the way to it
    f = FORCES | {MONITOR: out(0.0, -1.0, nearest=10.0)}
    c = SwarmCoordination(1, "hybrid", goal_clearance=1.0)
    p = perception(obstacle_points=[[3.0, particle_y, 0.0]])
    force, activity, _, _ = one(c, f, perceptions=[p], goals=[(np.array([6.0, 0.0, 0.0]), None)])
    assert activity["evaluator1"] == 1.0
    assert activity[TARGET] == (1.0 if pursued else 0.0)
    expected = FORCES[OBSTACLE].force + f[MONITOR].force
    if pursued:
        expected = expected + FORCES[TARGET].force
    expected = expected + FORCES[SEPARATION].force
    if not pursued:
        expected = expected + FORCES[HEURISTIC].force  # Evaluator 3: no goal pursued
    np.testing.assert_array_equal(force, expected)


# --- the swarm's coordination in the simulator ----------------------------------------------


def test_the_simulator_keeps_one_coordination_and_each_brain_reads_its_own_row():
    sim = Simulation(bench_scenario(4, 2.0))
    for _ in range(3):
        sim.step()
    coordination = sim.controllers[0].coordination.swarm
    assert coordination.robots == 4 and coordination.strategy == "hybrid"
    for i, brain in enumerate(sim.controllers):
        assert brain.coordination == (coordination, i)
    # the robots wander or avoid: heuristic wander ran for some, and they remember it
    assert coordination.heuristic_was_on.dtype == bool and coordination.was_holding.shape == (4,)


def test_brains_that_share_a_row_of_the_coordination_are_refused():
    sc = bench_scenario(2, 1.0)
    sim = Simulation(sc)
    a, b = sim.controllers
    b.coordination = a.coordination
    with pytest.raises(ValueError, match="coordination"):
        Swarm().step([a, b], sim.detect(sim.backend.state()), [(), ()])
