"""Heuristic wander behavior (thesis §3.2.2.4, §3.2.3.4) of a whole swarm, one row per robot.

At its start, and again every ``dwell`` s, the behavior rotates the robot's current direction
about the terrain normal n̂ by a random angle: θ uniform in [−θmax, θmax], quantised to a
multiple kθres of the turning resolution (|k| ≤ ⌊θmax/θres⌋, the printed step 4). It then pulls
with the constant Table 1 magnitude (F1 = 40) along that held direction, re-projected each tick
onto the tangent plane of the terrain under the robot.

Arrays: :class:`SwarmHeuristicWander` holds n robots' held directions (n, 3), the times they
were drawn (n,) s and the terrain normals their pulls were projected for (n, 3). A pull only
changes when the held direction or the normal does (on flat ground once per dwell), so
:meth:`SwarmHeuristicWander.respond` recomputes just those rows of the pulls (n, 3), all in
one pass, and answers with its rows' pulls as columns (:class:`Answers`); the draws come
from each robot's own generator, one per new direction. A robot runs the
behavior only on the ticks its coordination lets it (Evaluator 3), so the swarm passes the
rows that run this tick; each brain's unit holds its :class:`HeuristicWanderRow`. One robot
is a swarm of n = 1.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from controllers.behaviors.base import Answers, Behavior, BehaviorOutput, Stimulus
from controllers.fields import FieldParams, vector_length
from controllers.swarm_rows import SwarmRow, row_generators
from mjswarm.perceptions import Perceptions

X_AXIS = np.array([1.0, 0.0, 0.0])


def rotate_about(v: np.ndarray, axis: np.ndarray, angle: float) -> np.ndarray:
    """Rodrigues rotation of ``v`` (3,) about unit ``axis`` (3,) by ``angle`` rad (CCW):
    v·c + (axis × v)·s + axis·(axis·v)·(1 − c), per component in floats: the same operations
    as numpy's elementwise form and ``np.cross``, without their per-call overhead."""
    c, s = math.cos(angle), math.sin(angle)
    k = float(np.dot(axis, v))
    ax, ay, az = axis.tolist()
    vx, vy, vz = v.tolist()
    cx, cy, cz = ay * vz - az * vy, az * vx - ax * vz, ax * vy - ay * vx  # axis × v
    one_c = 1.0 - c
    return np.array(
        [
            vx * c + cx * s + ax * k * one_c,
            vy * c + cy * s + ay * k * one_c,
            vz * c + cz * s + az * k * one_c,
        ]
    )


def quantised_angle(rng: np.random.Generator, theta_max: float, theta_res: float) -> float:
    """θ ~ U(−θmax, θmax) rounded to a multiple of θres within ±⌊θmax/θres⌋·θres (rad)."""
    k_max = math.floor(theta_max / theta_res + 1e-9)
    k = round(rng.uniform(-theta_max, theta_max) / theta_res)
    return max(-k_max, min(k_max, k)) * theta_res


def tangent_unit(v: np.ndarray, normal: np.ndarray) -> np.ndarray | None:
    """``v`` projected onto the plane with ``normal`` and normalised; None if it vanishes."""
    t = v - float(np.dot(v, normal)) * normal
    n = vector_length(t)
    return t / n if n > 1e-9 else None


def tangent_units(v: np.ndarray, normals: np.ndarray) -> np.ndarray:
    """Rows of ``v`` (k, 3) projected onto the planes with ``normals`` (k, 3) and normalised,
    or ``v``'s row where the projection vanishes: :func:`tangent_unit` row by row, bit for
    bit (its dot products are added left to right, as here)."""
    x, y, z = v[:, 0], v[:, 1], v[:, 2]
    k = x * normals[:, 0] + y * normals[:, 1] + z * normals[:, 2]
    t = v - k[:, None] * normals
    length = np.sqrt(t[:, 0] * t[:, 0] + t[:, 1] * t[:, 1] + t[:, 2] * t[:, 2])
    ok = length > 1e-9
    return np.where(ok[:, None], t / np.where(ok, length, 1.0)[:, None], v)


class SwarmHeuristicWander:
    """Constant-magnitude pull along a randomly rotated direction held for ``dwell`` s, for
    ``robots`` robots (see the module docstring). ``theta_max`` and ``theta_res`` in rad;
    ``rngs``: each robot's generator (set later through :attr:`HeuristicWanderRow.rng` when
    None)."""

    name = "heuristic_wander"

    def __init__(
        self,
        params: FieldParams,
        robots: int,
        theta_max: float,
        theta_res: float,
        dwell: float,
        rngs: Sequence[np.random.Generator | None] | None = None,
    ) -> None:
        self.params = params
        self.robots = n = int(robots)
        self.theta_max = theta_max
        self.theta_res = theta_res
        self.dwell = dwell
        self.rngs = row_generators(rngs, n)
        self._magnitude = params.at(0.0)
        self.direction = np.zeros((n, 3))  # the held directions (where drawn)
        self.drawn = np.zeros(n, dtype=bool)
        self.since = np.full(n, -math.inf)  # s, when each was drawn
        self._normal = np.zeros((n, 3))  # the terrain normal each pull is projected for
        self._projected = np.zeros(n, dtype=bool)  # the pull is that of the held direction
        self._pull = np.zeros((n, 3))  # each robot's pull (where projected)

    def row(self, robot: int) -> HeuristicWanderRow:
        """Robot ``robot``'s view (the behavior its unit runs)."""
        return HeuristicWanderRow(self, robot)

    def reset(self, rows: np.ndarray) -> None:
        """The reset line of robots ``rows``: a fresh direction on their next response."""
        self.drawn[rows] = False
        self.since[rows] = -math.inf
        self._projected[rows] = False

    def respond(
        self, rows: np.ndarray, perceptions: Perceptions, at: np.ndarray | None = None
    ) -> Answers:
        """The responses of robots ``rows`` (k,) to their perceptions, robots ``at`` (k,) of
        ``perceptions`` (None: every robot), in order: a new direction where none is held or
        the dwell is over, then the pull along it on the terrain's tangent plane
        (``info["age"]`` s since it was drawn)."""
        rows = np.asarray(rows, dtype=np.int64)
        if len(rows) == 0:
            return Answers.quiet(0)
        at = perceptions.rows(at)
        t = perceptions.time
        normals = perceptions.terrain_normal[at]
        due = ~self.drawn[rows] | (t - self.since[rows] >= self.dwell)
        for j in due.nonzero()[0].tolist():
            r = rows.item(j)
            n = normals[j]
            d = tangent_unit(perceptions.heading[at.item(j)], n)
            if d is None:
                d = tangent_unit(X_AXIS, n)
            angle = quantised_angle(self.rngs[r], self.theta_max, self.theta_res)
            self.direction[r] = rotate_about(d, n, angle)
        drawn = rows[due]
        self.since[drawn] = t
        self.drawn[drawn] = True
        self._projected[drawn] = False
        same = (normals.view(np.uint64) == self._normal[rows].view(np.uint64)).all(axis=1)
        stale = ~(self._projected[rows] & same)  # the normal compared bit for bit
        if np.count_nonzero(stale):
            s = rows[stale]
            self._pull[s] = self._magnitude * tangent_units(self.direction[s], normals[stale])
            self._normal[s] = normals[stale]
            self._projected[s] = True
        triggered = np.full(len(rows), self._magnitude > 0.0)
        return Answers(self._pull[rows], triggered, {"age": t - self.since[rows]})


def heuristic_wander(
    params: FieldParams,
    rng: np.random.Generator,
    theta_max: float,
    theta_res: float,
    dwell: float,
) -> HeuristicWanderRow:
    """One robot's heuristic wander: the row of a swarm of one (angles in rad, ``dwell`` s)."""
    return SwarmHeuristicWander(params, 1, theta_max, theta_res, dwell, [rng]).row(0)


class HeuristicWanderRow(SwarmRow, Behavior):
    """One robot's heuristic wander: its row of a :class:`SwarmHeuristicWander`, run as a
    behavior (a pass of one) or handed its answer from the swarm's pass; ``rng`` its
    generator."""

    name = "heuristic_wander"
    swarm: SwarmHeuristicWander

    def __init__(self, swarm: SwarmHeuristicWander, robot: int) -> None:
        super().__init__(swarm, robot)
        self.params = swarm.params

    @property
    def direction(self) -> np.ndarray | None:
        """The held direction (3,) (a copy), None before the first or after a reset."""
        s, r = self.swarm, self.robot
        return s.direction[r].copy() if s.drawn.item(r) else None

    def reset(self) -> None:
        self.swarm.reset(np.array([self.robot]))

    def respond(self, stimulus: Stimulus) -> BehaviorOutput:
        return self.swarm.respond(np.array([self.robot]), Perceptions.of([stimulus.perception]))[0]
