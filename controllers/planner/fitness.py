"""Robot fitness for task allocation (thesis §4.2.2.7): the swarm's fitness state, applying
the function shapes of :mod:`controllers.planner.fitness_functions`.

F_success = F_trf + F_oas + F_c,
F_failure = F_cff + F_oaf and F_total = F_success − F_failure − F_d (§4.2.2.7.4). A robot
whose F_success − F_failure is below zero takes no part in task allocation (§6.5.3).

Frequencies are events per second since deployment; coverage is the fraction (0–1) of the
region the robot covered within the fitness coverage window (Table 12: 80 s); distance in m.

The fitness of a whole swarm is one :class:`SwarmFitness`, one row per robot (event counts,
event times, the encounter state, the terms' inputs and values as (n, ·) arrays), updated
for all its robots in one pass each tick (:meth:`SwarmFitness.update`); a robot reads and
feeds its row through :class:`FitnessRow`, and one robot is a swarm of n = 1. The
exponentials are taken by ``math.exp``, element by element, and only where a term's input
changed: numpy's vectorised ``exp`` differs from it in the last bit for some inputs.
"""

from __future__ import annotations

import math

import numpy as np

from controllers.planner.fitness_functions import TERM_SETS, FitnessParameters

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

_SUCCESS_TERMS = 3  # TERMS[:3] are success functions of a frequency or fraction
_NET = VALUES.index("net")
# columns of SwarmFitness._times and ._counts
_START, _SENSED, _T_CFF, _T_OAF = range(4)
_TARGETS, _AVOIDED, _OA_FAILURES, _COMM_FAILURES = range(4)
_ENCOUNTER, _ENCOUNTER_FAILED, _CONTACT = range(3)


def _exp(x: np.ndarray) -> np.ndarray:
    """e^x element by element with ``math.exp`` (bit for bit the scalar functions of
    :mod:`controllers.planner.fitness_functions`)."""
    return np.fromiter(map(math.exp, x.tolist()), float, len(x))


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
        # per term: the bound and the exponent's factor on each side (failure: F1, −f1, 0, 0)
        self._bound = np.array([s.F1 for s in success] + [f.F1 for f in failure])
        self._slope = np.array([-s.rates[0] for s in success] + [-f.rate for f in failure])
        self._bound_neg = np.array([s.F2 for s in success] + [0.0, 0.0])
        self._slope_neg = np.array([s.rates[1] for s in success] + [0.0, 0.0])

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
        terms; a row whose values changed gets a new :meth:`terms` dict."""
        k = len(rows)
        full = k == self.robots  # all rows (increasing): work on views of the state
        take = slice(None) if full else rows
        times, counts, flags = self._times[take], self._counts[take], self._flags[take]
        fresh = self._observe(times, counts, flags, t, obstacle_sensed, contact)
        if not full:
            self._times[rows], self._counts[rows], self._flags[rows] = times, counts, flags
        elapsed = t - times[:, _START]
        x = np.empty((k, len(TERMS)))
        # events per second; none yet at the first tick (n / ∞ = 0, as the scalar's 0.0)
        x[:, :2] = counts[:, :2] / np.where(elapsed > 0, elapsed, np.inf)[:, None]
        x[:, 2] = coverage
        since = t[:, None] - times[:, _T_CFF:]  # NaN: never failed
        since[~(since >= 0.0)] = -np.inf  # no failure yet (or a later one): the term is 0
        x[:, 3:] = since
        changed = (x != self._inputs[take]) & self._on
        self._inputs[take] = x
        terms = self._terms[take]
        who, which = np.nonzero(changed)
        moved = fresh  # the rows whose values change: a first tick, or a term's value moved
        if len(who):
            value = self._evaluate(x[who, which], which)
            moved = moved.copy()
            moved[who[value != terms[who, which]]] = True
            terms[who, which] = value
            if not full:
                self._terms[rows] = terms
        new = moved.nonzero()[0]
        if len(new):
            self._new_values(rows[new], terms[new])

    def _new_values(self, at: np.ndarray, terms: np.ndarray) -> None:
        """Rows ``at`` (m,) have new ``terms`` (m, 5): their :data:`VALUES` and dicts."""
        values = np.empty((len(at), len(VALUES)))
        values[:, : len(TERMS)] = terms
        values[:, 5] = terms[:, 0] + terms[:, 1] + terms[:, 2]  # F_success, left to right
        values[:, 6] = terms[:, 3] + terms[:, 4]  # F_failure
        values[:, 7] = values[:, 5] - values[:, 6]
        self.values[at] = values
        dicts = self._dicts
        for r, v in zip(at.tolist(), values.tolist(), strict=True):
            dicts[r] = dict(zip(VALUES, v, strict=True))

    def _observe(
        self,
        times: np.ndarray,
        counts: np.ndarray,
        flags: np.ndarray,
        t: np.ndarray,
        sensed: np.ndarray,
        contact: np.ndarray,
    ) -> np.ndarray:
        """The encounter bookkeeping of one tick on the gathered rows (changed in place);
        returns which rows were observed for the first time (k,) bool."""
        start = times[:, _START]
        fresh = np.isnan(start)
        start[fresh] = t[fresh]
        encounter, failed = flags[:, _ENCOUNTER], flags[:, _ENCOUNTER_FAILED]
        onset = contact & ~flags[:, _CONTACT]
        counts[:, _OA_FAILURES] += onset
        times[onset, _T_OAF] = t[onset]
        failed |= onset
        flags[:, _CONTACT] = contact
        begins = sensed & ~encounter
        failed[begins] = contact[begins]
        encounter |= sensed
        times[sensed, _SENSED] = t[sensed]
        ends = ~sensed & encounter & (t - times[:, _SENSED] >= self.clear_time)
        counts[:, _AVOIDED] += ends & ~failed
        encounter[ends] = False
        failed[ends] = False
        return fresh

    def _evaluate(self, x: np.ndarray, which: np.ndarray) -> np.ndarray:
        """Term ``which[j]`` at input ``x[j]`` (m,): a success function of a frequency or
        fraction (F1·(1 − e^(−f1·x)) for x ≥ 0, F2·(1 − e^(f2·x)) below), or a failure
        function of the time since the failure (F1·e^(−f1·Δt); 0 for Δt = −∞, no failure)."""
        out = np.empty(len(x))
        success = which < _SUCCESS_TERMS
        if np.count_nonzero(success):
            xs, ws = x[success], which[success]
            pos = xs >= 0.0
            exponent = np.where(pos, self._slope[ws] * xs, self._slope_neg[ws] * xs)
            bound = np.where(pos, self._bound[ws], self._bound_neg[ws])
            out[success] = bound * (1.0 - _exp(exponent))
        failure = ~success
        if np.count_nonzero(failure):
            xf, wf = x[failure], which[failure]
            failed = xf >= 0.0
            values = np.zeros(len(xf))
            values[failed] = self._bound[wf[failed]] * _exp(self._slope[wf[failed]] * xf[failed])
            out[failure] = values
        return out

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
