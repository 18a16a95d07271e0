"""Robot fitness for task allocation (thesis §4.2.2.7).

Two function shapes. Success (§4.2.2.7.2), for target reaching frequency, obstacle avoidance
success frequency, coverage and distance to the task::

    F_s(x) = u(x)·F1·(1 − e^(−f1·x)) + u(−x)·F2·(1 − e^(f2·x)),   f1 = ln 2 / x⁺_0.5

Failure (§4.2.2.7.3), for communication failure and obstacle avoidance failure::

    F_f(t) = u(t − t0)·F1·e^(−f1·(t − t0)),   f1 = ln 2 / (t⁺_0.5 − t0)

with t0 the time of the last failure. F_success = F_trf + F_oas + F_c,
F_failure = F_cff + F_oaf and F_total = F_success − F_failure − F_d (§4.2.2.7.4). A robot
whose F_success − F_failure is below zero takes no part in task allocation (§6.5.3).

Frequencies are events per second since deployment; coverage is the fraction (0–1) of the
region the robot covered within the fitness coverage window (Table 12: 80 s); distance in m.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

__all__ = [
    "rate_for_half",
    "x_at_fraction",
    "success_fitness",
    "failure_fitness",
    "SuccessParams",
    "FailureParams",
    "FitnessParameters",
    "TABLE6",
    "TABLE12",
    "PRESETS",
    "TERM_SETS",
    "FitnessTerms",
    "FitnessTracker",
]

LN2 = math.log(2.0)


def rate_for_half(x_half: float) -> float:
    """Increase (or descent) rate f that reaches half the bound at ``x_half``: ln 2 / x_0.5."""
    return LN2 / x_half


def x_at_fraction(fraction: float, rate: float) -> float:
    """The x at which a success function reaches ``fraction`` of F1 (0.5 → x_0.5, 0.9 → x_0.9 =
    ln 10 / f1)."""
    return -math.log(1.0 - fraction) / rate


def success_fitness(x: float, F1: float, f1: float, F2: float = 0.0, f2: float = 0.0) -> float:
    """F_s(x) of §4.2.2.7.2; bounded by F1 (x → ∞) and F2 (x → −∞)."""
    if x >= 0.0:
        return F1 * (1.0 - math.exp(-f1 * x))
    return F2 * (1.0 - math.exp(f2 * x))


def failure_fitness(t: float, t0: float | None, F1: float, f1: float) -> float:
    """F_f(t) of §4.2.2.7.3 for a last failure at ``t0`` s (None: never failed → 0)."""
    if t0 is None or t < t0:
        return 0.0
    return F1 * math.exp(-f1 * (t - t0))


@dataclass(frozen=True)
class SuccessParams:
    """A success function: bound ``F1`` at ``x_half`` (x⁺_0.5), optional negative side ``F2``
    with ``x_half_neg`` (|x⁻_0.5|). The thesis's tables all have F2 = 0."""

    F1: float
    x_half: float
    F2: float = 0.0
    x_half_neg: float | None = None

    @cached_property
    def _rates(self) -> tuple[float, float]:
        """(f1, f2): the increase and descent rates, computed once."""
        f2 = rate_for_half(self.x_half_neg) if self.x_half_neg else 0.0
        return rate_for_half(self.x_half), f2

    def __call__(self, x: float) -> float:
        f1, f2 = self._rates
        return success_fitness(x, self.F1, f1, self.F2, f2)


@dataclass(frozen=True)
class FailureParams:
    """A failure function: ``F1`` at the failure, half of it ``t_half`` s later (t⁺_0.5 − t0)."""

    F1: float
    t_half: float

    @cached_property
    def _rate(self) -> float:
        """f1, the descent rate, computed once."""
        return rate_for_half(self.t_half)

    def __call__(self, t: float, t0: float | None) -> float:
        return failure_fitness(t, t0, self.F1, self._rate)


@dataclass(frozen=True)
class FitnessParameters:
    """The six fitness functions' parameters."""

    target_reaching: SuccessParams
    communication_failure: FailureParams
    avoidance_success: SuccessParams
    avoidance_failure: FailureParams
    coverage: SuccessParams
    distance: SuccessParams


TABLE6 = FitnessParameters(
    target_reaching=SuccessParams(20.0, 0.01),
    communication_failure=FailureParams(50.0, 500.0),
    avoidance_success=SuccessParams(5.0, 0.20),
    avoidance_failure=FailureParams(50.0, 100.0),
    coverage=SuccessParams(5.0, 0.15),
    distance=SuccessParams(5.0, 25.0),
)
"""Table 6 (§4.2.2.7.4). The fault-tolerance results of §6.5.3 (−28.5, −40, recovery times)
match these failure parameters."""

TABLE12 = FitnessParameters(
    target_reaching=SuccessParams(20.0, 0.01),
    communication_failure=FailureParams(10.0, 0.01),
    avoidance_success=SuccessParams(5.0, 0.2),
    avoidance_failure=FailureParams(10.0, 0.5),
    coverage=SuccessParams(5.0, 0.15),
    distance=SuccessParams(5.0, 25.0),
)
"""Table 12 (§6.5.1), the failure half-lives read literally as t⁺_0.5 − t0 in s
(see docs/thesis-notes.md)."""

PRESETS = {"table6": TABLE6, "table12": TABLE12}

TERM_SETS = {
    "all": frozenset({"trf", "cff", "oas", "oaf", "coverage", "distance"}),
    "target_reaching": frozenset({"trf"}),
    "coverage": frozenset({"coverage"}),
    "distance": frozenset({"distance"}),
}
"""Which fitness functions are enabled (Tables 13–16); disabled ones contribute 0."""


@dataclass(frozen=True)
class FitnessTerms:
    """One robot's fitness values at one time (distance excluded: it is relative to a task)."""

    trf: float
    oas: float
    coverage: float
    cff: float
    oaf: float

    @property
    def success(self) -> float:
        """F_success = F_trf + F_oas + F_c."""
        return self.trf + self.oas + self.coverage

    @property
    def failure(self) -> float:
        """F_failure = F_cff + F_oaf."""
        return self.cff + self.oaf

    @property
    def net(self) -> float:
        """F_success − F_failure: below zero the robot neither bids nor is acknowledged."""
        return self.success - self.failure

    def as_dict(self) -> dict[str, float]:
        """The five terms and the sums, name → value (a new dict)."""
        success, failure = self.success, self.failure
        return {
            "trf": self.trf,
            "oas": self.oas,
            "coverage": self.coverage,
            "cff": self.cff,
            "oaf": self.oaf,
            "success": success,
            "failure": failure,
            "net": success - failure,
        }


class FitnessTracker:
    """Counts one robot's success and failure events and evaluates its fitness.

    Obstacle avoidance is judged per encounter: an encounter starts when the obstacle sensor
    sees obstacle points and ends once none were seen for ``clear_time`` s; it is a success if
    the chassis touched nothing meanwhile. Every contact onset is an obstacle avoidance
    failure. Times are on the robot's own clock (s).
    """

    def __init__(
        self, params: FitnessParameters, terms: str = "all", clear_time: float = 1.0
    ) -> None:
        self.params = params
        self.enabled = TERM_SETS[terms]
        self.clear_time = clear_time
        self.start: float | None = None
        self.targets_reached = 0
        self.avoided = 0
        self.avoidance_failures = 0
        self.communication_failures = 0
        self.last_communication_failure: float | None = None
        self.last_avoidance_failure: float | None = None
        self._encounter = False
        self._encounter_failed = False
        self._last_sensed = -math.inf
        self._in_contact = False
        self._terms_key: tuple | None = None  # the inputs of ``_terms``
        self._terms: FitnessTerms | None = None

    def observe(self, t: float, obstacle_sensed: bool, contact: bool) -> None:
        """Feed one tick of the obstacle sensor and bump sensor."""
        if self.start is None:
            self.start = t
        if contact and not self._in_contact:
            self.avoidance_failures += 1
            self.last_avoidance_failure = t
            self._encounter_failed = True
        self._in_contact = contact
        if obstacle_sensed:
            if not self._encounter:
                self._encounter, self._encounter_failed = True, contact
            self._last_sensed = t
        elif self._encounter and t - self._last_sensed >= self.clear_time:
            if not self._encounter_failed:
                self.avoided += 1
            self._encounter = self._encounter_failed = False

    def target_reached(self, t: float) -> None:
        """A target (task) was reached and executed, alone or allocated (§4.2.2.7)."""
        self.targets_reached += 1

    def communication_failure(self, t: float) -> None:
        """A communication task failed (lock failure, allocated task not reached, §6.5.3.1)."""
        self.communication_failures += 1
        self.last_communication_failure = t

    def terms(self, t: float, coverage: float) -> FitnessTerms:
        """The fitness values at time ``t`` with the robot's current ``coverage`` fraction.

        Most ticks nothing they depend on changed (no target reached or obstacle avoided yet,
        same coverage, never failed): the last terms are then returned again. The failure
        terms depend on ``t`` only once a failure happened. ``params`` and ``enabled`` are
        fixed after construction."""
        elapsed = t - self.start if self.start is not None else 0.0
        trf_rate = self.targets_reached / elapsed if elapsed > 0 else 0.0
        oas_rate = self.avoided / elapsed if elapsed > 0 else 0.0
        t_cff, t_oaf = self.last_communication_failure, self.last_avoidance_failure
        failed = t_cff is not None or t_oaf is not None
        key = (trf_rate, oas_rate, coverage, t_cff, t_oaf, t if failed else None)
        if key != self._terms_key:
            p, on = self.params, self.enabled
            self._terms = FitnessTerms(
                trf=p.target_reaching(trf_rate) if "trf" in on else 0.0,
                oas=p.avoidance_success(oas_rate) if "oas" in on else 0.0,
                coverage=p.coverage(coverage) if "coverage" in on else 0.0,
                cff=p.communication_failure(t, t_cff) if "cff" in on and t_cff is not None else 0.0,
                oaf=p.avoidance_failure(t, t_oaf) if "oaf" in on and t_oaf is not None else 0.0,
            )
            self._terms_key = key
        return self._terms

    def distance(self, distance: float) -> float:
        """F_d for a task ``distance`` m away (0 when the distance term is disabled)."""
        return self.params.distance(distance) if "distance" in self.enabled else 0.0

    def total(self, t: float, coverage: float, distance: float) -> float:
        """F_total = F_success − F_failure − F_d relative to a task ``distance`` m away."""
        return self.terms(t, coverage).net - self.distance(distance)
