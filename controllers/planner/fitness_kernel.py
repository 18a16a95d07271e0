"""One tick of the swarm's fitness (thesis §4.2.2.7), compiled by numba: the encounter
bookkeeping, the six functions' inputs and the terms whose input changed, one pass over the
robots (:meth:`controllers.planner.fitness.SwarmFitness.update` holds the state and the
meaning of each column).

Per robot, as the array version did it element by element: obstacle avoidance is judged per
encounter (it starts when the obstacle sensor sees points and ends once none were seen for
``clear_time`` s; a success if the chassis touched nothing meanwhile; every contact onset is
a failure); the inputs are the events per second since the first observation (targets
reached, obstacles avoided), the coverage fraction and the time since each failure (−∞:
none yet); a term is evaluated again only where its input changed, with ``math.exp`` (numba's
is the C library's, as Python's is: the same bits).
"""

from __future__ import annotations

import math

import numba
import numpy as np

__all__ = [
    "AVOIDED", "COMM_FAILURES", "CONTACT", "ENCOUNTER", "ENCOUNTER_FAILED", "OA_FAILURES",
    "SENSED", "START", "TARGETS", "T_CFF", "T_OAF", "fitness_tick",
]  # fmt: skip

# columns of the state: times (s), counts, flags (SwarmFitness._times, ._counts, ._flags)
START, SENSED, T_CFF, T_OAF = range(4)
TARGETS, AVOIDED, OA_FAILURES, COMM_FAILURES = range(4)
ENCOUNTER, ENCOUNTER_FAILED, CONTACT = range(3)
_SUCCESS_TERMS = 3  # terms 0-2 are success functions of a frequency or fraction


@numba.njit(cache=True, nogil=True)
def fitness_tick(
    rows: np.ndarray,
    t: np.ndarray,
    sensed: np.ndarray,
    contact: np.ndarray,
    coverage: np.ndarray,
    times: np.ndarray,
    counts: np.ndarray,
    flags: np.ndarray,
    inputs: np.ndarray,
    terms: np.ndarray,
    values: np.ndarray,
    on: np.ndarray,
    shape: np.ndarray,
    clear_time: float,
) -> np.ndarray:
    """Advance robots ``rows`` (k,) one tick in place: their own clocks ``t`` (k,) s, whether
    the obstacle sensor saw points and the chassis touched an obstacle (k,) bool, their
    coverage fractions (k,). State rows: ``times`` (n, 4) s, ``counts`` (n, 4), ``flags``
    (n, 3), the terms' last ``inputs`` and ``terms`` (n, 5) and ``values`` (n, 8: the terms,
    F_success, F_failure, F_success − F_failure); ``on`` (5,) the enabled terms; ``shape``
    (5, 4) per term its bound, exponent factor, bound and factor below zero. Returns the
    robots (of ``rows``, in order) whose values changed: a first tick, or a term that moved."""
    k = rows.shape[0]
    moved = np.zeros(k, dtype=np.bool_)
    x = np.empty(5)
    for i in range(k):
        r = rows[i]
        now = t[i]
        # the encounter bookkeeping (§4.2.2.7.3)
        fresh = math.isnan(times[r, START])
        if fresh:
            times[r, START] = now
        onset = contact[i] and not flags[r, CONTACT]
        if onset:
            counts[r, OA_FAILURES] += 1
            times[r, T_OAF] = now
            flags[r, ENCOUNTER_FAILED] = True
        flags[r, CONTACT] = contact[i]
        if sensed[i]:
            if not flags[r, ENCOUNTER]:
                flags[r, ENCOUNTER_FAILED] = contact[i]
            flags[r, ENCOUNTER] = True
            times[r, SENSED] = now
        elif flags[r, ENCOUNTER] and now - times[r, SENSED] >= clear_time:
            if not flags[r, ENCOUNTER_FAILED]:
                counts[r, AVOIDED] += 1
            flags[r, ENCOUNTER] = False
            flags[r, ENCOUNTER_FAILED] = False
        # the inputs: events per second (none yet at the first tick: n / ∞ = 0), coverage,
        # the time since each failure (−∞: none yet, or a later one)
        elapsed = now - times[r, START]
        per = elapsed if elapsed > 0 else math.inf
        x[0] = counts[r, TARGETS] / per
        x[1] = counts[r, AVOIDED] / per
        x[2] = coverage[i]
        for j in range(3, 5):
            since = now - times[r, T_CFF + j - 3]
            x[j] = since if since >= 0.0 else -math.inf
        changed = fresh
        for j in range(5):
            if on[j] and x[j] != inputs[r, j]:
                value = _term(x[j], j, shape)
                if value != terms[r, j]:
                    changed = True
                terms[r, j] = value
            inputs[r, j] = x[j]
        if changed:
            moved[i] = True
            for j in range(5):
                values[r, j] = terms[r, j]
            values[r, 5] = terms[r, 0] + terms[r, 1] + terms[r, 2]  # F_success
            values[r, 6] = terms[r, 3] + terms[r, 4]  # F_failure
            values[r, 7] = values[r, 5] - values[r, 6]
    return rows[moved]


@numba.njit(cache=True, nogil=True, inline="always")
def _term(x: float, j: int, shape: np.ndarray) -> float:
    """Term ``j`` at input ``x``: a success function of a frequency or fraction
    (F1·(1 − e^(−f1·x)) for x ≥ 0, F2·(1 − e^(f2·x)) below), or a failure function of the
    time since the failure (F1·e^(−f1·Δt); 0 for Δt = −∞, no failure)."""
    if j < _SUCCESS_TERMS:
        if x >= 0.0:
            return shape[j, 0] * (1.0 - math.exp(shape[j, 1] * x))
        return shape[j, 2] * (1.0 - math.exp(shape[j, 3] * x))
    if x >= 0.0:
        return shape[j, 0] * math.exp(shape[j, 1] * x)
    return 0.0
