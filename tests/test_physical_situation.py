"""The physical situation (§3.2.2.9) of a whole swarm as arrays, one row per robot: a robot
that does not move for the window is stuck and escapes for the escape time, one that pursues a
goal without progress fires the goal minimum, rows are independent of each other and of who
shares the pass, and one robot is a swarm of n = 1."""

from __future__ import annotations

import math

import numpy as np

from controllers.behaviors.physical_situation import (
    GOAL_MINIMUM,
    LOCAL_MINIMUM,
    NOT_STUCK,
    PHYSICAL_STUCK,
    SwarmSituation,
)
from mjswarm.bench import bench_scenario
from mjswarm.sim import Simulation

DT = 0.1  # s, the control tick
ARGS = dict(
    window=5.0,
    distance=0.5,
    slip_speed=0.5,
    escape_time=3.0,
    noise=(10.0, 10.0, 10.0),
    wheel_radius=0.1,
    progress_window=10.0,
    progress_distance=1.0,
    progress_escape_time=20.0,
)


def swarm(n: int, seeds=None, **kw) -> SwarmSituation:
    seeds = range(n) if seeds is None else seeds
    return SwarmSituation(n, rngs=[np.random.default_rng(s) for s in seeds], **(ARGS | kw))


def tick(s: SwarmSituation, t, positions, wheels=None, exempt=None, goals=None, rows=None):
    k = len(positions)
    s.update(
        t,
        np.arange(k) if rows is None else np.asarray(rows),
        np.asarray(positions, dtype=float),
        np.zeros((k, 2)) if wheels is None else np.asarray(wheels, dtype=float),
        np.zeros(k, dtype=bool) if exempt is None else np.asarray(exempt),
        np.full((k, 2), np.nan) if goals is None else np.asarray(goals, dtype=float),
    )
    return s.kind.copy(), s.onset.copy(), s.noise


def test_a_robot_that_does_not_move_for_the_window_is_stuck_and_escapes_for_the_escape_time():
    # Robot 0 stands still, robot 1 drives at 1 m/s, robot 2 stands still but holds (exempt).
    s = swarm(3)
    kinds, onsets = [], []
    for k in range(140):
        kind, onset, noise = tick(
            s, DT * k, [(0.0, 0.0), (DT * k, 0.0), (5.0, 5.0)], exempt=[False, False, True]
        )
        kinds.append(kind)
        onsets.append(onset)
        if kind[0] != NOT_STUCK:
            assert np.all(np.abs(noise[0]) <= 10.0) and np.any(noise[0])
        assert not np.any(noise[1:])
    kinds, onsets = np.array(kinds), np.array(onsets)
    # the first tick the 5 s window is full (t = 5 s), then once the window that starts
    # afresh after the 3 s escape (t = 8 s) is full again (t = 13 s)
    assert np.flatnonzero(onsets[:, 0]).tolist() == [50, 130]
    assert np.all(kinds[50:80, 0] == LOCAL_MINIMUM) and np.all(kinds[80:130, 0] == NOT_STUCK)
    assert not kinds[:, 1:].any() and not onsets[:, 1:].any()


def test_wheels_turning_while_the_robot_stays_is_physically_stuck():
    s = swarm(2)
    for k in range(51):
        kind, onset, _ = tick(
            s, DT * k, [(1.0, 1.0), (2.0, 2.0)], wheels=[(20.0, 20.0), (0.0, 0.0)]
        )
    assert kind.tolist() == [PHYSICAL_STUCK, LOCAL_MINIMUM] and onset.all()


def test_a_robot_pursuing_a_goal_without_progress_fires_the_goal_minimum():
    # Robot 0 circles 2 m around (0, 0) at 2 m/s, its goal 20 m away: it keeps moving (the
    # position window never fires) but gets no nearer for 10 s. Robot 1 drives to its goal.
    s = swarm(2)
    goals = [(20.0, 0.0), (20.0, 10.0)]
    kinds, onsets = [], []
    for k in range(300):
        a = 0.1 * k
        kind, onset, _ = tick(
            s, DT * k, [(2 * math.cos(a), 2 * math.sin(a)), (0.1 * k, 10.0)], goals=goals
        )
        kinds.append(kind)
        onsets.append(onset)
    kinds, onsets = np.array(kinds), np.array(onsets)
    first = int(np.flatnonzero(onsets[:, 0])[0])
    assert 100 <= first <= 170  # 10 s after its last 1 m improvement
    assert np.all(kinds[first : first + 200, 0] == GOAL_MINIMUM)
    assert not kinds[:190, 1].any()  # 1 m/s towards its goal: never (it reaches it at 19 s)
    # without a goal (or with the watch off) the circling robot is never stuck
    off = swarm(1, progress_window=0.0)
    free = swarm(1)
    for k in range(300):
        a = 0.1 * k
        p = [(2 * math.cos(a), 2 * math.sin(a))]
        assert tick(off, DT * k, p, goals=[goals[0]])[0][0] == NOT_STUCK
        assert tick(free, DT * k, p)[0][0] == NOT_STUCK


def _inputs(rng: np.random.Generator, n: int, ticks: int, segment: int = 150):
    """Random walks that stall, hold, gain and lose goals (each robot's mode, hold and goal
    drawn per ``segment`` ticks): positions, wheels, exempt and goals, (ticks, n, …)."""
    seg = ticks // segment + 1

    def per_segment(a):
        return np.repeat(a, segment, axis=0)[:ticks]

    speed = per_segment(rng.choice([0.0, 0.02, 0.3], size=(seg, n, 1)))
    positions = 50.0 + np.cumsum(speed * rng.normal(size=(ticks, n, 2)), axis=0)
    wheels = per_segment(rng.choice([0.0, 20.0], size=(seg, n, 1))) * rng.uniform(
        -1, 1, (ticks, n, 2)
    )
    exempt = per_segment(rng.random((seg, n)) < 0.2)
    goals = per_segment(
        np.where(rng.random((seg, n, 1)) < 0.7, rng.uniform(0, 100, (seg, n, 2)), np.nan)
    )
    return positions, wheels, exempt, goals


def test_each_row_is_what_its_robot_gets_alone_bit_for_bit():
    n, ticks = 8, 1200
    positions, wheels, exempt, goals = _inputs(np.random.default_rng(3), n, ticks)
    together = swarm(n, seeds=range(10, 10 + n), capacity=4)  # and its rings must grow
    alone = [swarm(1, seeds=[10 + i]) for i in range(n)]
    fired = set()
    for k in range(ticks):
        t = DT * k
        # robot 3 sits out the odd ticks: a pass over the other rows leaves its row alone
        rows = np.array([i for i in range(n) if i != 3 or k % 2 == 0])
        tick(
            together, t, positions[k, rows], wheels[k, rows], exempt[k, rows], goals[k, rows], rows
        )
        for i in rows.tolist():
            kind, onset, noise = tick(
                alone[i], t, positions[k, [i]], wheels[k, [i]], exempt[k, [i]], goals[k, [i]]
            )
            assert together.kind[i] == kind[0] and together.onset[i] == onset[0]
            assert together.noise[i].tobytes() == noise[0].tobytes()
            fired.add(int(kind[0]))
    assert fired == {NOT_STUCK, LOCAL_MINIMUM, PHYSICAL_STUCK, GOAL_MINIMUM}


def test_the_simulator_keeps_one_situation_and_each_brain_reads_its_own_row():
    sim = Simulation(bench_scenario(4, 2.0))
    for _ in range(3):
        record = sim.step()
    situation = sim.controllers[0].situation.swarm
    assert situation.robots == 4
    for i, brain in enumerate(sim.controllers):
        assert brain.situation.swarm is situation and brain.situation.robot == i
        # three ticks in its own window; a robot holding at its task keeps none (exempt)
        held = record.outputs[i].activity["state_evaluation"] == 1.0
        assert situation.window_entries(i) == (0 if held else 3)
        v = brain.situation.verdict()
        assert v.stuck == situation.kind[i] and v.noise is not None
