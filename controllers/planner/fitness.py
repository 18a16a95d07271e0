"""Robot fitness for task allocation (thesis §4.2.2.7): the swarm's fitness state, applying
the function shapes of :mod:`controllers.planner.fitness_functions`.

F_success = F_trf + F_oas + F_c,
F_failure = F_cff + F_oaf and F_total = F_success − F_failure − F_d (§4.2.2.7.4). A robot
whose F_success − F_failure is below zero takes no part in task allocation (§6.5.3).

Frequencies are events per second since deployment; coverage is the fraction (0–1) of the
region the robot covered within the fitness coverage window (Table 12: 80 s); distance in m.

The fitness of a whole swarm is one :class:`SwarmFitness`, one row per robot (event counts,
event times, the encounter state, the terms' inputs and values as (n, ·) arrays), updated
for all its robots in one compiled pass each tick (:meth:`SwarmFitness.update`,
:mod:`controllers.planner.fitness_kernel`); a robot reads and feeds its row through
:class:`FitnessRow`, and one robot is a swarm of n = 1. The exponentials are the C library's
``exp``, as ``math.exp`` and the scalar functions of
:mod:`controllers.planner.fitness_functions` take them (numpy's vectorised ``exp`` differs in
the last bit for some inputs), and only where a term's input changed.
"""

from __future__ import annotations

import math

import numpy as np

from controllers.planner.fitness_functions import TERM_SETS, FitnessParameters
from controllers.planner.fitness_kernel import AVOIDED as _AVOIDED
from controllers.planner.fitness_kernel import COMM_FAILURES as _COMM_FAILURES
from controllers.planner.fitness_kernel import OA_FAILURES as _OA_FAILURES
from controllers.planner.fitness_kernel import SENSED as _SENSED
from controllers.planner.fitness_kernel import START as _START
from controllers.planner.fitness_kernel import T_CFF as _T_CFF
from controllers.planner.fitness_kernel import T_OAF as _T_OAF
from controllers.planner.fitness_kernel import TARGETS as _TARGETS
from controllers.planner.fitness_kernel import fitness_tick

__all__ = [
    "TERMS",
    "VALUES",
    "SwarmFitness",
    "FitnessRow",
]

TERMS = ("trf", "oas", "coverage", "cff", "oaf")
"""The five terms of a robot at one time, in the order of its row (distance excluded: it is
relative to a task)."""
VALUES = (*TERMS, "success", "failure", "net")
"""A row of :attr:`SwarmFitness.values`: the five terms, F_success, F_failure and
F_success − F_failure."""

_NET = VALUES.index("net")


class SwarmFitness:
    """The fitness of ``robots`` robots (§4.2.2.7) under ``params``, one row per robot.

    Obstacle avoidance is judged per encounter: an encounter starts when the obstacle sensor
    sees obstacle points and ends once none were seen for ``clear_time`` s; it is a success if
    the chassis touched nothing meanwhile. Every contact onset is an obstacle avoidance
    failure. ``terms`` names the enabled functions (:data:`TERM_SETS`; disabled ones are 0).
    Times are on each robot's own clock (s).

    Per robot: the times of its first observation, of the last obstacle seen and of its last
    communication and avoidance failure (NaN: none yet) as ``_times`` (n, 4); its targets
    reached, obstacles avoided, avoidance and communication failures as ``_counts`` (n, 4);
    whether it is in an encounter, whether that encounter failed and whether it is touching
    as ``_flags`` (n, 3). ``values`` (n, 8) holds each row's :data:`VALUES` as of its last
    :meth:`update` (NaN before the first); a term is evaluated again only where its input
    (frequency, coverage fraction, time since the failure) changed.
    """

    def __init__(
        self, params: FitnessParameters, robots: int, terms: str = "all", clear_time: float = 1.0
    ) -> None:
        self.params = params
        self.enabled = TERM_SETS[terms]
        self.clear_time = float(clear_time)
        self.robots = n = int(robots)
        self._times = np.full((n, 4), np.nan)
        self._times[:, _SENSED] = -np.inf
        self._counts = np.zeros((n, 4), dtype=np.int64)
        self._flags = np.zeros((n, 3), dtype=bool)
        self._inputs = np.full((n, len(TERMS)), np.nan)  # each term's input when last evaluated
        self._terms = np.zeros((n, len(TERMS)))  # the terms' values (disabled ones stay 0)
        self.values = np.full((n, len(VALUES)), np.nan)
        self._dicts: list[dict[str, float]] = [{} for _ in range(n)]
        p = params
        success = (p.target_reaching, p.avoidance_success, p.coverage)
        failure = (p.communication_failure, p.avoidance_failure)
        self._on = np.array([name in self.enabled for name in TERMS])
        # per term: the bound and the exponent's factor at and above zero, then below (the
        # failure functions: F1, −f1, 0, 0)
        self._shape = np.array(
            [[f.F1, -f.rates[0], f.F2, f.rates[1]] for f in success]
            + [[f.F1, -f.rate, 0.0, 0.0] for f in failure],
            dtype=float,
        )
        # load (or compile) the kernel now, not on the first tick
        none = np.zeros(0)
        fitness_tick(
            np.zeros(0, dtype=np.intp), none, none.astype(bool), none.astype(bool), none,
            self._times, self._counts, self._flags, self._inputs, self._terms, self.values,
            self._on, self._shape, self.clear_time,
        )  # fmt: skip

    def row(self, robot: int) -> FitnessRow:
        """Robot ``robot``'s row."""
        return FitnessRow(self, robot)

    def update(
        self,
        rows: np.ndarray,
        t: np.ndarray,
        obstacle_sensed: np.ndarray,
        contact: np.ndarray,
        coverage: np.ndarray,
    ) -> None:
        """One tick of the robots ``rows`` (k,) (increasing): their own clocks ``t`` (k,) s,
        whether the obstacle sensor saw points and the chassis touched an obstacle (k,) bool,
        and their coverage fractions (k,) (0-1). Feeds the encounters, then evaluates the
        terms, in one compiled pass (:func:`~controllers.planner.fitness_kernel.fitness_tick`);
        a row whose values changed gets a new :meth:`terms` dict."""
        moved = fitness_tick(
            np.asarray(rows, dtype=np.intp),
            np.asarray(t, dtype=float),
            np.asarray(obstacle_sensed, dtype=bool),
            np.asarray(contact, dtype=bool),
            np.asarray(coverage, dtype=float),
            self._times,
            self._counts,
            self._flags,
            self._inputs,
            self._terms,
            self.values,
            self._on,
            self._shape,
            self.clear_time,
        )
        if len(moved):
            dicts, values = self._dicts, self.values[moved].tolist()
            for r, v in zip(moved.tolist(), values, strict=True):
                dicts[r] = dict(zip(VALUES, v, strict=True))

    def distance(self, distance: float) -> float:
        """F_d for a task ``distance`` m away (0 when the distance term is disabled)."""
        return self.params.distance(distance) if "distance" in self.enabled else 0.0

    def nets(self, rows: np.ndarray) -> np.ndarray:
        """F_success − F_failure (k,) of robots ``rows`` (k,) as of the last update (NaN
        before a robot's first)."""
        return self.values[rows, _NET]


class FitnessRow:
    """One robot's row of a :class:`SwarmFitness`: its events in, its terms out."""

    def __init__(self, swarm: SwarmFitness, robot: int) -> None:
        self.swarm = swarm
        self.robot = robot

    def update(self, t: float, obstacle_sensed: bool, contact: bool, coverage: float) -> None:
        """:meth:`SwarmFitness.update` of this robot alone (a pass of one)."""
        self.swarm.update(
            np.array([self.robot]),
            np.array([t], dtype=float),
            np.array([obstacle_sensed]),
            np.array([contact]),
            np.array([coverage], dtype=float),
        )

    def target_reached(self, t: float) -> None:
        """A target (task) was reached and executed, alone or allocated (§4.2.2.7)."""
        self.swarm._counts[self.robot, _TARGETS] += 1

    def communication_failure(self, t: float) -> None:
        """A communication task failed (lock failure, allocated task not reached, §6.5.3.1)
        at ``t`` s (own clock)."""
        self.swarm._counts[self.robot, _COMM_FAILURES] += 1
        self.swarm._times[self.robot, _T_CFF] = t

    @property
    def net(self) -> float:
        """F_success − F_failure as of the last update (NaN before the first): below zero the
        robot neither bids nor is acknowledged."""
        return self.swarm.values.item(self.robot, _NET)

    @property
    def terms(self) -> dict[str, float]:
        """:data:`VALUES` name → value as of the last update (empty before the first): the
        same dict until the values change, so copy it before changing it."""
        return self.swarm._dicts[self.robot]

    def distance(self, distance: float) -> float:
        """F_d for a task ``distance`` m away (0 when the distance term is disabled)."""
        return self.swarm.distance(distance)

    def _count(self, column: int) -> int:
        return int(self.swarm._counts[self.robot, column])

    @property
    def targets_reached(self) -> int:
        """Targets reached so far."""
        return self._count(_TARGETS)

    @property
    def avoided(self) -> int:
        """Obstacle encounters ended without contact so far."""
        return self._count(_AVOIDED)

    @property
    def avoidance_failures(self) -> int:
        """Contact onsets so far."""
        return self._count(_OA_FAILURES)

    @property
    def communication_failures(self) -> int:
        """Communication failures so far."""
        return self._count(_COMM_FAILURES)

    def _time(self, column: int) -> float | None:
        t = self.swarm._times.item(self.robot, column)
        return None if math.isnan(t) else t

    @property
    def start(self) -> float | None:
        """Own clock at the first observation (s), None before it."""
        return self._time(_START)

    @property
    def last_communication_failure(self) -> float | None:
        """Own clock at the last communication failure (s), None if none."""
        return self._time(_T_CFF)

    @property
    def last_avoidance_failure(self) -> float | None:
        """Own clock at the last avoidance failure (s), None if none."""
        return self._time(_T_OAF)
