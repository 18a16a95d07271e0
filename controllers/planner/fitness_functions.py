"""The fitness functions of thesis §4.2.2.7 and their parameters (Tables 6, 12).

Two function shapes. Success (§4.2.2.7.2), for target reaching frequency, obstacle avoidance
success frequency, coverage and distance to the task::

    F_s(x) = u(x)·F1·(1 − e^(−f1·x)) + u(−x)·F2·(1 − e^(f2·x)),   f1 = ln 2 / x⁺_0.5

Failure (§4.2.2.7.3), for communication failure and obstacle avoidance failure::

    F_f(t) = u(t − t0)·F1·e^(−f1·(t − t0)),   f1 = ln 2 / (t⁺_0.5 − t0)

with t0 the time of the last failure. x is in the term's own unit (events per second, a
fraction, m); t and t0 in s. The swarm's fitness state that applies them is
:mod:`controllers.planner.fitness`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

__all__ = [
    "LN2",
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
    def rates(self) -> tuple[float, float]:
        """(f1, f2) in 1/x: the increase and descent rates, computed once."""
        f2 = rate_for_half(self.x_half_neg) if self.x_half_neg else 0.0
        return rate_for_half(self.x_half), f2

    def __call__(self, x: float) -> float:
        f1, f2 = self.rates
        return success_fitness(x, self.F1, f1, self.F2, f2)


@dataclass(frozen=True)
class FailureParams:
    """A failure function: ``F1`` at the failure, half of it ``t_half`` s later (t⁺_0.5 − t0)."""

    F1: float
    t_half: float

    @cached_property
    def rate(self) -> float:
        """f1 in 1/s, the descent rate, computed once."""
        return rate_for_half(self.t_half)

    def __call__(self, t: float, t0: float | None) -> float:
        return failure_fitness(t, t0, self.F1, self.rate)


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
