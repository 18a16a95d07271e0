"""Heuristic wander (§3.2.3.4) of a whole swarm as arrays, one row per robot: each robot holds
its direction for the dwell time and pulls along it on its terrain's tangent plane, rows run
only when their coordination lets them and are independent of who shares the pass, and one
robot is a swarm of n = 1."""

from __future__ import annotations

import math

import numpy as np
import pytest

from controllers.behaviors.heuristic_wander import SwarmHeuristicWander, tangent_unit
from controllers.fields import FieldParams
from mjswarm.bench import bench_scenario
from mjswarm.perceptions import Perceptions
from mjswarm.sim import Simulation
from mjswarm.types import Perception

DT = 0.1  # s
THETA_MAX, THETA_RES, DWELL = math.radians(60), math.radians(10), 4.0


def wanders(n: int, seeds) -> SwarmHeuristicWander:
    rngs = [np.random.default_rng(s) for s in seeds]
    return SwarmHeuristicWander(FieldParams(40.0), n, THETA_MAX, THETA_RES, DWELL, rngs)


def perception(t: float, heading: np.ndarray, normal: np.ndarray) -> Perception:
    return Perception(0, t, np.zeros(3), 0.0, heading, np.zeros(3), normal, 0, True)


def respond_all(s: SwarmHeuristicWander, t: float, headings, normals):
    ps = [perception(t, h, n) for h, n in zip(headings, normals, strict=True)]
    return s.respond(np.arange(len(ps)), Perceptions.of(ps))


def test_each_robot_holds_its_direction_for_the_dwell_and_pulls_on_its_tangent_plane():
    s = wanders(3, range(3))
    tilted = np.array([0.0, math.sin(0.3), math.cos(0.3)])
    normals = [np.array([0.0, 0.0, 1.0]), tilted, np.array([0.0, 0.0, 1.0])]
    headings = [np.array([1.0, 0.0, 0.0]), np.array([0.0, 1.0, 0.0]), np.array([-1.0, 0.0, 0.0])]
    first = respond_all(s, 0.0, headings, normals)
    for out, n in zip(first, normals, strict=True):
        assert np.linalg.norm(out.force) == pytest.approx(40.0) and out.triggered
        assert abs(np.dot(out.force, n)) < 1e-9
    turned = [np.array([0.0, -1.0, 0.0])] * 3  # new headings: held until the dwell is over
    held = respond_all(s, 3.9, turned, normals)
    for a, b in zip(first, held, strict=True):
        assert a.force.tobytes() == b.force.tobytes() and b.info["age"] == pytest.approx(3.9)
    renewed = respond_all(s, 4.0, turned, normals)
    for out in list(renewed)[::2]:  # on flat ground: within ±60° of the new heading, a 10° multiple
        turn = math.degrees(math.atan2(out.force[1], out.force[0])) + 90.0
        assert abs(turn) <= 60.0 + 1e-9 and turn / 10.0 == pytest.approx(round(turn / 10.0))
    assert all(a.force.tobytes() == f.force.tobytes() for a, f in zip(first, held, strict=True))
    s.reset(np.array([1]))
    assert s.row(1).direction is None and s.row(0).direction is not None


def test_each_row_is_what_its_robot_gets_alone_bit_for_bit():
    n, ticks = 6, 400
    rng = np.random.default_rng(5)
    together = wanders(n, range(20, 20 + n))
    alone = [wanders(1, [20 + i]) for i in range(n)]
    for k in range(ticks):
        t = DT * k
        on = np.flatnonzero(rng.random(n) < 0.7)  # the rows their coordination lets run
        fresh = on[rng.random(len(on)) < 0.05]  # and those reset first
        tilt = rng.choice([0.0, 0.0, 0.2], size=n) * rng.random(n)
        normals = np.column_stack([np.zeros(n), np.sin(tilt), np.cos(tilt)])
        yaw = rng.uniform(-np.pi, np.pi, n)
        headings = np.column_stack([np.cos(yaw), np.sin(yaw), np.zeros(n)])
        ps = Perceptions.of([perception(t, headings[i], normals[i]) for i in range(n)])
        together.reset(fresh)
        outs = together.respond(on, ps, on)  # rows on of the batch
        for i, out in zip(on.tolist(), outs, strict=True):
            if i in fresh:
                alone[i].reset(np.array([0]))
            (one,) = alone[i].respond(np.array([0]), Perceptions.of([ps[i]]))
            assert out.force.tobytes() == one.force.tobytes()
            assert out.info == one.info and out.triggered == one.triggered
            if tilt[i] > 0:
                want = 40.0 * tangent_unit(together.row(i).direction, normals[i])
                assert out.force.tobytes() == want.tobytes()


def test_the_simulator_keeps_one_wander_and_each_brain_reads_its_own_row():
    sim = Simulation(bench_scenario(4, 2.0))
    for _ in range(3):
        sim.step()
    wander = sim.controllers[0].heuristic_wander.swarm
    assert wander.robots == 4
    for i, brain in enumerate(sim.controllers):
        assert brain.heuristic_wander.swarm is wander and brain.heuristic_wander.robot == i
        assert brain.behaviors["heuristic_wander"] is brain.heuristic_wander
