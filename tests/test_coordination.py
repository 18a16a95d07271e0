"""Evaluators 1-3 and the three coordination strategies (thesis §3.2.1.1, §5.3)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from controllers.behaviors.base import ZERO3, Behavior, BehaviorOutput, BehaviorUnit, Stimulus
from controllers.behaviors.state_evaluation import Buses
from controllers.coordination import (
    ADAPTIVE,
    BEHAVIORS,
    COMMUNICATION,
    HEURISTIC,
    MONITOR,
    OBSTACLE,
    SEPARATION,
    TARGET,
    Coordinator,
    evaluator1,
    evaluator2,
    evaluator3,
    goal_spared,
    path_clear,
    sum_forces,
)
from controllers.lowlevel import DiffDriveParams, command_from_force, twist_towards
from mjswarm.types import Perception


def out(x=0.0, y=0.0, triggered=True, **info) -> BehaviorOutput:
    return BehaviorOutput(np.array([x, y, 0.0]), triggered, info)


OFF = BehaviorOutput()


# --- Evaluator 1 ----------------------------------------------------------------------------


def test_evaluator1_is_inactive_without_obstacle_or_monitor_activity():
    e = evaluator1(OFF, OFF, goal_distance=3.0, goal_exception=True)
    assert not e.active and not e.inhibits_goal and not np.any(e.force)


@pytest.mark.parametrize("oa, em", [(True, False), (False, True), (True, True)])
def test_evaluator1_sums_both_responses_and_inhibits_goals_when_either_is_active(oa, em):
    o = out(1.0, 2.0, nearest=2.0) if oa else OFF
    m = out(-3.0, 0.5, nearest=3.0) if em else OFF
    e = evaluator1(o, m, goal_distance=10.0, goal_exception=True)
    assert e.active and e.inhibits_goal
    np.testing.assert_allclose(e.force, o.force + m.force)


def test_evaluator1_goal_exception_spares_a_goal_nearer_than_the_obstacle():
    o = out(1.0, 0.0, nearest=3.0)
    assert not evaluator1(o, OFF, goal_distance=1.0, goal_exception=True).inhibits_goal
    assert evaluator1(o, OFF, goal_distance=3.5, goal_exception=True).inhibits_goal
    assert evaluator1(o, OFF, goal_distance=1.0, goal_exception=False).inhibits_goal
    assert evaluator1(o, out(nearest=0.5), goal_distance=1.0, goal_exception=True).inhibits_goal


# --- Evaluator 2 ----------------------------------------------------------------------------


def test_evaluator2_communication_active_at_previous_step_keeps_priority():
    tr, cm = out(distance=1.0), out(distance=30.0)
    assert evaluator2(tr, cm, previous=COMMUNICATION) == COMMUNICATION


def test_evaluator2_otherwise_the_nearer_location_wins():
    assert evaluator2(out(distance=1.0), out(distance=30.0), previous=TARGET) == TARGET
    assert evaluator2(out(distance=10.0), out(distance=4.0), previous=TARGET) == COMMUNICATION
    assert evaluator2(out(distance=10.0), out(distance=4.0), previous=None) == COMMUNICATION


def test_evaluator2_a_lone_active_behavior_wins_and_none_when_both_idle():
    assert evaluator2(out(distance=5.0), OFF, previous=COMMUNICATION) == TARGET
    assert evaluator2(OFF, out(distance=5.0), previous=None) == COMMUNICATION
    assert evaluator2(OFF, OFF, previous=COMMUNICATION) is None


# --- Evaluator 3 ----------------------------------------------------------------------------


def test_evaluator3_heuristic_wander_acts_only_without_adaptive_wander_or_goal():
    assert evaluator3(adaptive_active=False, goal_active=False)
    assert not evaluator3(adaptive_active=True, goal_active=False)
    assert not evaluator3(adaptive_active=False, goal_active=True)


# --- strategies on constructed behavior outputs ---------------------------------------------


class Fixed(Behavior):
    """A behavior with a fixed response; counts resets."""

    def __init__(self, name: str, response: BehaviorOutput) -> None:
        self.name = name
        self.response = response
        self.resets = 0

    def respond(self, stimulus: Stimulus) -> BehaviorOutput:
        return self.response

    def reset(self) -> None:
        self.resets += 1


def stimulus() -> Stimulus:
    return Stimulus(
        Perception(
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
    )


def units(**responses) -> dict[str, BehaviorUnit]:
    return {n: BehaviorUnit(Fixed(n, responses.get(n, OFF))) for n in BEHAVIORS}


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
    c = Coordinator(units(**FORCES), "hybrid")
    r = c.step(stimulus(), Buses())
    assert r.activity[OBSTACLE] == r.activity[MONITOR] == r.activity[SEPARATION] == 1.0
    assert r.activity[TARGET] == r.activity[COMMUNICATION] == r.activity[ADAPTIVE] == 0.0
    assert r.activity[HEURISTIC] == 1.0 and r.activity["evaluator1"] == 1.0
    np.testing.assert_allclose(r.force, [-5.0, -1.0 + 3.0 + 40.0, 0.0])
    np.testing.assert_allclose(sum(r.behavior_forces.values()), r.force)


def test_hybrid_without_obstacles_pursues_the_evaluator2_winner_and_suppresses_both_wanders():
    f = FORCES | {OBSTACLE: OFF, MONITOR: OFF}
    c = Coordinator(units(**f), "hybrid")
    r = c.step(stimulus(), Buses())
    assert r.activity["evaluator2"] == 1.0  # target reaching (6 m) beats communication (20 m)
    assert r.activity[TARGET] == 1.0 and r.activity[COMMUNICATION] == 0.0
    assert r.activity[ADAPTIVE] == r.activity[HEURISTIC] == 0.0
    np.testing.assert_allclose(r.force, [20.0, 3.0, 0.0])  # target + separation


def test_hybrid_communication_keeps_the_lead_once_it_won():
    f = FORCES | {OBSTACLE: OFF, MONITOR: OFF, TARGET: OFF}
    us = units(**f)
    c = Coordinator(us, "hybrid")
    assert c.step(stimulus(), Buses()).activity["evaluator2"] == 2.0
    us[TARGET].behavior.response = out(20.0, 0.0, distance=1.0)  # a nearer target appears
    r = c.step(stimulus(), Buses())
    assert r.activity["evaluator2"] == 2.0 and r.activity[COMMUNICATION] == 1.0


def test_hybrid_adaptive_wander_excludes_heuristic_wander_and_failure_hands_over():
    f = {SEPARATION: OFF, ADAPTIVE: out(40.0, 0.0), HEURISTIC: out(0.0, 40.0)}
    us = units(**f)
    c = Coordinator(us, "hybrid")
    r = c.step(stimulus(), Buses())
    assert r.activity[ADAPTIVE] == 1.0 and r.activity[HEURISTIC] == 0.0
    np.testing.assert_allclose(r.force, [40.0, 0.0, 0.0])
    us[ADAPTIVE].behavior.response = OFF  # no wander point found
    r = c.step(stimulus(), Buses())
    assert r.activity[HEURISTIC] == 1.0 and r.activity["evaluator3"] == 1.0
    assert us[HEURISTIC].behavior.resets == 1  # a fresh heuristic wander started
    c.step(stimulus(), Buses())
    assert us[HEURISTIC].behavior.resets == 1  # … and continues


def test_state_evaluation_lines_act_in_the_hybrid_strategy():
    f = FORCES | {OBSTACLE: OFF, MONITOR: OFF}
    c = Coordinator(units(**f), "hybrid")
    stuck = Buses(inhibit=frozenset({TARGET, COMMUNICATION, ADAPTIVE}))
    r = c.step(stimulus(), stuck, noise=np.array([1.0, -2.0, 0.5]))
    assert r.activity[TARGET] == 0.0 and r.activity[HEURISTIC] == 1.0
    np.testing.assert_allclose(r.force, [1.0, 3.0 + 40.0 - 2.0, 0.5])
    np.testing.assert_allclose(r.behavior_forces["physical_situation"], [1.0, -2.0, 0.5])
    held = Buses(suppress=frozenset({TARGET, COMMUNICATION, ADAPTIVE, HEURISTIC}))
    r = c.step(stimulus(), held)
    np.testing.assert_allclose(r.force, [0.0, 3.0, 0.0])  # only robot separation left


def test_subsumption_outputs_the_single_highest_priority_active_behavior():
    c = Coordinator(units(**FORCES), "subsumption")
    r = c.step(stimulus(), Buses())
    np.testing.assert_allclose(r.force, FORCES[OBSTACLE].force)
    assert [n for n, v in r.activity.items() if v and n in BEHAVIORS] == [OBSTACLE]
    assert r.activity["evaluator1"] == 0.0
    c2 = Coordinator(
        units(**(FORCES | {OBSTACLE: OFF, MONITOR: OFF, SEPARATION: OFF})), "subsumption"
    )
    np.testing.assert_allclose(c2.step(stimulus(), Buses()).force, FORCES[COMMUNICATION].force)


def test_motor_schema_sums_every_active_behavior():
    c = Coordinator(units(**FORCES), "motor_schema")
    r = c.step(stimulus(), Buses())
    np.testing.assert_allclose(r.force, sum(o.force for o in FORCES.values()))
    assert all(r.activity[n] == 1.0 for n in BEHAVIORS)
    r = c.step(stimulus(), Buses(inhibit=frozenset({ADAPTIVE})))
    np.testing.assert_allclose(
        r.force, sum(o.force for o in FORCES.values()) - FORCES[ADAPTIVE].force
    )


def test_unknown_strategy_and_missing_units_are_rejected():
    with pytest.raises(ValueError, match="strategy"):
        Coordinator(units(), "vote")
    partial = units()
    del partial[TARGET]
    with pytest.raises(ValueError, match="target_reaching"):
        Coordinator(partial)


def test_result_lists_every_behavior_then_the_evaluators_and_only_active_forces():
    c = Coordinator(units(**(FORCES | {MONITOR: OFF})), "hybrid")
    r = c.step(stimulus(), Buses(), noise=np.zeros(3))
    assert list(r.activity) == list(BEHAVIORS) + ["evaluator1", "evaluator2", "evaluator3"]
    assert all(type(v) is float for v in r.activity.values())
    assert list(r.behavior_forces) == [OBSTACLE, SEPARATION, HEURISTIC]  # zero noise: not listed
    noisy = c.step(stimulus(), Buses(), noise=[0.0, 0.5, 0.0])
    np.testing.assert_array_equal(noisy.behavior_forces["physical_situation"], [0.0, 0.5, 0.0])
    np.testing.assert_allclose(noisy.force, r.force + [0.0, 0.5, 0.0])


# --- final response to wheel speeds (controllers.lowlevel) -----------------------------------


def _facing_x() -> Perception:
    """A robot at the origin on flat ground, facing +x."""
    return stimulus().perception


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


# --- exact force sums and the lazy goal-exception path check ---------------------------------


def test_sum_forces_adds_left_to_right_bit_for_bit_like_numpy():
    rng = np.random.default_rng(3)
    pool = [np.zeros(3), -np.zeros(3), np.array([-0.0, 0.0, -0.0]), ZERO3]
    for _ in range(300):
        k = int(rng.integers(1, 8))
        vs = [
            pool[int(rng.integers(len(pool)))] if rng.random() < 0.4 else rng.normal(0, 50, 3)
            for _ in range(k)
        ]
        expected = vs[0]
        for v in vs[1:]:
            expected = expected + v
        got = sum_forces(vs)
        assert got.dtype == np.float64 and got.shape == (3,)
        assert got.tobytes() == np.asarray(expected, dtype=float).tobytes()
        assert got is not vs[0]


def test_goal_spared_runs_the_path_check_only_when_the_distances_do_not_decide():
    calls = []

    def clear() -> bool:
        calls.append(1)
        return True

    o, m = out(1.0, 0.0, nearest=3.0), out(0.0, 1.0, nearest=5.0)
    assert goal_spared(o, m, 2.0, clear) and not calls  # nearer than the obstacle
    assert not goal_spared(o, m, 6.0, clear) and not calls  # beyond the slope / banned point
    assert goal_spared(o, m, 4.0, clear) and len(calls) == 1  # the path decides


def test_path_clear_looks_for_particles_near_the_straight_path_only():
    pos, goal = np.array([0.0, 0.0, 0.0]), np.array([10.0, 0.0, 0.0])
    assert path_clear(pos, goal, np.zeros((0, 3)), 1.0)
    assert not path_clear(pos, goal, np.array([[5.0, 0.5, 0.0]]), 1.0)
    assert path_clear(pos, goal, np.array([[5.0, 1.5, 0.0], [-2.0, 0.0, 0.0]]), 1.0)
    assert path_clear(pos, goal, np.array([[12.0, 0.0, 0.0]]), 1.0)  # beyond the goal


@pytest.mark.parametrize("particle_y, pursued", [(3.0, True), (0.2, False)])
def test_hybrid_goal_exception_with_clearance_spares_a_goal_with_a_clear_path(particle_y, pursued):
    # the goal (6 m) is beyond the nearest obstacle particle (2 m) but nearer than the slope
    # point (10 m): it is pursued only when no particle lies within 1 m of the way to it
    f = FORCES | {MONITOR: out(0.0, -1.0, nearest=10.0)}
    c = Coordinator(units(**f), "hybrid", goal_clearance=1.0)
    p = dataclasses.replace(
        stimulus().perception, obstacle_points=np.array([[3.0, particle_y, 0.0]])
    )
    s = Stimulus(p, target_goal=np.array([6.0, 0.0, 0.0]))
    r = c.step(s, Buses())
    assert r.activity["evaluator1"] == 1.0
    assert r.activity[TARGET] == (1.0 if pursued else 0.0)
    expected = FORCES[OBSTACLE].force + f[MONITOR].force
    if pursued:
        expected = expected + FORCES[TARGET].force
    expected = expected + FORCES[SEPARATION].force
    if not pursued:
        expected = expected + FORCES[HEURISTIC].force  # Evaluator 3: no goal pursued
    np.testing.assert_array_equal(r.force, expected)
