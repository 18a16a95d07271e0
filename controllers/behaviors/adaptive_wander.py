"""Adaptive wander behavior (thesis §3.2.2.5, §3.2.3.5.2) of a whole swarm, one row per robot:
fuse each robot's time-varying maps into its next wander point and pull towards it with the
constant Table 1 magnitude (F1 = 40).

A robot without a point searches its maps for one (steps 1-4 of "Adaptive Next Wander
Direction Generation": :func:`controllers.behaviors.wander_point.next_wander_point`), then
goes there (step 5) for t_est = |P_r − P_wp| / E{v_r}, or until within ``arrive`` m of it, and
searches again. When no candidate survives the behavior is not triggered for now (heuristic
wander takes over, Evaluator 3); it searches again after ``retry`` s (the maps only change at
their updates).

Arrays: :class:`SwarmAdaptiveWander` holds n robots' wander points (n, 2) m, whether each
holds one, when it was chosen and its t_est (n,) s, when a failed search may be retried (n,) s
and the last search's counts (n, 2). :meth:`SwarmAdaptiveWander.respond` answers the rows that
run this tick in one pass: the expiry test, t_est and the pulls as arrays; only the rows that
search go one by one (each in its own robot's maps, its pick one draw from its own
generator). A robot runs the behavior on the ticks its state evaluation does not suppress it,
so the swarm passes the rows that run; each brain's unit holds its
:class:`AdaptiveWanderRow`. One robot is a swarm of n = 1.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np

from controllers.behaviors.base import Answers, Behavior, BehaviorOutput, Stimulus
from controllers.behaviors.wander_point import next_wander_point
from controllers.fields import FieldParams
from controllers.maps import RobotMaps
from controllers.swarm_rows import SwarmRow, row_generators
from mjswarm.perceptions import Perceptions

if TYPE_CHECKING:
    from mjswarm.scenario_behaviors import BehaviorsConfig


class SwarmAdaptiveWander:
    """Map-fusing wander towards a chosen wander point for the robots whose maps are ``maps``
    (row r: ``maps[r]``, the robot's rows of the swarm's maps); see the module docstring.
    ``cfg``: the scenario's behaviors section (its ``adaptive_*`` settings); ``retry`` s
    between failed searches; ``rngs``: each robot's generator (set later through
    :attr:`AdaptiveWanderRow.rng` when None)."""

    name = "adaptive_wander"

    def __init__(
        self,
        params: FieldParams,
        maps: Sequence[RobotMaps],
        cfg: BehaviorsConfig,
        retry: float,
        rngs: Sequence[np.random.Generator | None] | None = None,
    ) -> None:
        self.params = params
        self.maps = list(maps)
        self.robots = n = len(self.maps)
        self.cfg = cfg
        self.angle = math.radians(cfg.adaptive_angle_threshold)  # rad
        self.arrive = cfg.adaptive_arrive_distance  # m
        self.retry = retry
        self.rngs = row_generators(rngs, n)
        self.point = np.zeros((n, 2))  # m, each robot's wander point (where holding)
        self.holding = np.zeros(n, dtype=bool)
        self.since = np.full(n, -math.inf)  # s, when the point was chosen
        self.t_est = np.zeros(n)  # s, how long it is held at most
        self.next_search = np.full(n, -math.inf)  # s, no search before (after a failed one)
        self.searched = np.zeros(n, dtype=bool)  # a search ran since the last reset
        self.counts = np.zeros((n, 2))  # the last search's free cells and candidates

    def row(self, robot: int) -> AdaptiveWanderRow:
        """Robot ``robot``'s view (the behavior its unit runs)."""
        return AdaptiveWanderRow(self, robot)

    def reset(self, rows: np.ndarray) -> None:
        """The reset line of robots ``rows``: no point, and a search on their next response."""
        self.holding[rows] = False
        self.since[rows] = -math.inf
        self.t_est[rows] = 0.0
        self.next_search[rows] = -math.inf
        self.searched[rows] = False

    def respond(
        self,
        rows: np.ndarray,
        perceptions: Perceptions,
        mean_speeds: Sequence[float],
        at: np.ndarray | None = None,
    ) -> Answers:
        """The responses of robots ``rows`` (k,) to their perceptions, robots ``at`` (k,) of
        ``perceptions`` (None: every robot), with their mean speeds E{v_r} ``mean_speeds``
        (k,) m/s, in order: a held point is
        dropped once its t_est is over or the robot is within ``arrive`` m of it; a robot
        without one searches (when its retry time has come); a robot with one is pulled
        towards it (``info``: the last search's ``free`` and ``candidates``, ``distance`` m
        to the point and its ``t_est`` s)."""
        rows = np.asarray(rows, dtype=np.int64)
        k = len(rows)
        if k == 0:
            return Answers.quiet(0)
        at = perceptions.rows(at)
        t = perceptions.time
        xy = perceptions.position[at, :2]
        point = self.point[rows]
        dist = _lengths(point - xy)
        holding = self.holding[rows]
        holding &= ~((t - self.since[rows] >= self.t_est[rows]) | (dist < self.arrive))
        search = ~holding & (t >= self.next_search[rows] - 1e-9)
        fresh = np.zeros(k, dtype=bool)
        for j in search.nonzero()[0].tolist():
            r = rows.item(j)
            found, info = next_wander_point(
                self.maps[r],
                xy[j],
                perceptions.heading[at.item(j), :2],
                self.rngs[r],
                self.cfg,
                self.angle,
            )
            self.searched[r] = True
            self.counts[r] = info["free"], info["candidates"]
            if found is None:
                self.next_search[r] = t + self.retry
            else:
                point[j] = found
                fresh[j] = True
        d = point - xy  # (k, 2) m to each point
        if np.count_nonzero(fresh):
            dist = _lengths(d)
            new = rows[fresh]
            self.point[new] = point[fresh]
            self.since[new] = t
            speed = np.maximum(np.asarray(mean_speeds, dtype=float)[fresh], 1e-6)
            self.t_est[new] = dist[fresh] / speed
            holding |= fresh
        self.holding[rows] = holding
        return self._outputs(rows, holding, d, dist)

    def _outputs(
        self, rows: np.ndarray, holding: np.ndarray, d: np.ndarray, dist: np.ndarray
    ) -> Answers:
        """Each row's answer: the pull along ``d`` (k, 2) m (lengths ``dist`` (k,) m) where
        ``holding``, else no force; its info."""
        k = len(rows)
        force = np.zeros((k, 3))
        triggered = np.zeros(k, dtype=bool)
        on = holding.nonzero()[0]
        if len(on):
            h = dist[on]
            mag = np.asarray(self.params.magnitude(h), dtype=float)
            s = mag / np.maximum(h, 1e-9)
            force[on, 0] = d[on, 0] * s
            force[on, 1] = d[on, 1] * s
            force[on, 2] = 0.0 * s
            triggered[on] = mag > 0.0
        searched = self.searched[rows]
        counts = np.where(searched[:, None], self.counts[rows], math.nan)
        info = {
            "free": counts[:, 0],
            "candidates": counts[:, 1],
            "distance": np.where(holding, dist, math.nan),
            "t_est": np.where(holding, self.t_est[rows], math.nan),
        }
        return Answers(force, triggered, info)


def _lengths(d: np.ndarray) -> np.ndarray:
    """Row lengths (k,) m of ``d`` (k, 2): the same arithmetic as ``vector_length`` of each
    2-vector (its dot product adds the two squares, then the square root)."""
    dx, dy = d[:, 0], d[:, 1]
    return np.sqrt(dx * dx + dy * dy)


class AdaptiveWanderRow(SwarmRow, Behavior):
    """One robot's adaptive wander: its row of a :class:`SwarmAdaptiveWander`, run as a
    behavior (a pass of one) or handed its answer from the swarm's pass; ``maps`` the robot's
    maps it searches, ``rng`` its generator."""

    name = "adaptive_wander"
    swarm: SwarmAdaptiveWander

    def __init__(self, swarm: SwarmAdaptiveWander, robot: int) -> None:
        super().__init__(swarm, robot)
        self.params = swarm.params
        self.maps = swarm.maps[robot]

    @property
    def point(self) -> np.ndarray | None:
        """The wander point (2,) m held (a copy), None when there is none."""
        s, r = self.swarm, self.robot
        return s.point[r].copy() if s.holding.item(r) else None

    @property
    def t_est(self) -> float:
        """How long (s) the point is held at most, from when it was chosen."""
        return self.swarm.t_est.item(self.robot)

    def reset(self) -> None:
        self.swarm.reset(np.array([self.robot]))

    def respond(self, stimulus: Stimulus) -> BehaviorOutput:
        r = np.array([self.robot])
        return self.swarm.respond(r, Perceptions.of([stimulus.perception]), [stimulus.mean_speed])[
            0
        ]
