"""The potential-field force law of thesis eq. (1) and the Table 1 parameter sets.

Every external behavior turns a distance X (m) into a unitless force magnitude |F| with four
regions (§3.2.2.10, Fig 15): R1 constant F1 for X < x1; R2 = m/X² + n falling from F1 at x1 to
F2 at x2; R3 linear from F2 at x2 to F3 at x3; R4 constant F3 beyond x3.

The R2 coefficients in the printed eq. (1) are garbled; solving m/x1² + n = F1 and
m/x2² + n = F2 gives m = (F1 − F2)·x1²·x2² / (x2² − x1²) and n = F1 − (F1 − F2)·x2²/(x2² − x1²),
which is what the printed form means (its denominators read x1²x2² where x2² − x1² belongs).

Speed: a :class:`FieldParams` computes its R2/R3 coefficients once; one distance is evaluated
in plain floats (:meth:`FieldParams.at`), and short arrays (the usual few obstacle particles or
robots) point by point the same way, which is several times cheaper than numpy's per-call
overhead on tiny arrays. Every path does the same floating-point operations in the same order,
so they give the same values bit for bit. The fields of many points on many robots at once
are summed by :func:`summed_forces` (one robot: its only row block).
"""

from __future__ import annotations

import dataclasses
import itertools
import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass

import numpy as np

INF = math.inf

#: Arrays up to this many distances are evaluated point by point in floats, longer ones in numpy.
SMALL = 32


@dataclass(frozen=True)
class FieldParams:
    """Eq. (1) parameters: forces ``f1`` ≥ ``f2`` ≥ ``f3`` (unitless) and region bounds
    ``x1`` ≤ ``x2`` ≤ ``x3`` in m. ``INF`` bounds mean "not applicable" (Table 1 NA(∞)): a
    wander field with x1 = ∞ is the constant F1 at every distance."""

    f1: float
    f2: float = 0.0
    f3: float = 0.0
    x1: float = INF
    x2: float = INF
    x3: float = INF

    def __post_init__(self) -> None:
        if not self.x1 > 0:
            raise ValueError(f"x1 must be positive, got {self.x1}")
        if not (self.x1 <= self.x2 <= self.x3):
            raise ValueError(f"expected x1 <= x2 <= x3, got {self.x1}, {self.x2}, {self.x3}")
        # R2: m/X² + n (its limit F2 when it reaches to infinity); R3: slope·X + F2 − slope·x2
        # (F2 when it reaches to infinity). Set only when the region is not empty.
        m = n = slope = slope_x2 = 0.0
        if self.x2 > self.x1 and not math.isinf(self.x2):
            d = self.x2**2 - self.x1**2
            m = (self.f1 - self.f2) * self.x1**2 * self.x2**2 / d
            n = self.f1 - (self.f1 - self.f2) * self.x2**2 / d
        if self.x3 > self.x2 and not math.isinf(self.x2) and not math.isinf(self.x3):
            slope = (self.f2 - self.f3) / (self.x2 - self.x3)
            slope_x2 = slope * self.x2
        coefficients = {
            "_f1": float(self.f1),
            "_f2": float(self.f2),
            "_f3": float(self.f3),
            "_r2_flat": math.isinf(self.x2),
            "_r3_flat": math.isinf(self.x3),
            "_m": m,
            "_n": n,
            "_slope": slope,
            "_slope_x2": slope_x2,
        }
        for name, value in coefficients.items():
            object.__setattr__(self, name, value)

    def at(self, x: float) -> float:
        """|F| of eq. (1) at one distance ``x`` (m), as a float.

        NaN falls in no region and gives F3, as in :func:`force_magnitude`.
        """
        if x < self.x1:
            return self._f1
        if x < self.x2:  # R2: x1 ≤ x < x2
            return self._f2 if self._r2_flat else self._m / (x * x) + self._n
        if x < self.x3:  # R3: x2 ≤ x < x3 (x2 is finite here)
            return self._f2 if self._r3_flat else self._slope * x + self._f2 - self._slope_x2
        return self._f3

    def magnitude(self, x: np.ndarray | float) -> np.ndarray | float:
        """|F| of eq. (1) at distance(s) ``x`` (m): a float for a float ``x``, else an array
        of ``x``'s shape."""
        if isinstance(x, float):
            return self.at(x)
        return force_magnitude(x, self)

    @property
    def reach(self) -> float:
        """Distance (m) beyond which the force is F3 (zero for most fields)."""
        return self.x3


def ordered(f1: float, f2: float, f3: float, x1: float, x2: float, x3: float) -> FieldParams:
    """FieldParams with region bounds forced into order (x2 ≥ x1, x3 ≥ x2).

    Table 1 writes bounds relative to sensor ranges (e.g. tangential x2 = ODSR/2 − 1.5); for
    short ranges they cross, and a crossed region is taken as empty.
    """
    x2 = max(x2, x1)
    return FieldParams(f1, f2, f3, x1, x2, max(x3, x2))


def force_magnitude(x: np.ndarray | float, p: FieldParams) -> np.ndarray:
    """Eq. (1): the force magnitude at distance(s) ``x`` (m) for parameters ``p``; an array of
    ``x``'s shape."""
    x = np.asarray(x, dtype=float)
    if x.size <= SMALL:
        at = p.at
        return np.array([at(v) for v in x.ravel().tolist()], dtype=float).reshape(x.shape)
    return _magnitude_array(x, p)


def _magnitude_array(x: np.ndarray, p: FieldParams) -> np.ndarray:
    """Eq. (1) on a float array ``x`` (m): the formulas of :meth:`FieldParams.at`, each taken
    where ``x`` falls in its region. A region's formula sees ``x`` clipped to its region, so the
    elements of the other regions (0, inf) raise no floating-point warning."""
    r2 = p._f2 if p._r2_flat else p._m / ((xr := np.maximum(x, p.x1)) * xr) + p._n
    r3 = p._f2 if p._r3_flat else p._slope * np.minimum(x, p.x3) + p._f2 - p._slope_x2
    return np.where(x < p.x1, p._f1, np.where(x < p.x2, r2, np.where(x < p.x3, r3, p._f3)))


def table1(psr: float, odsr: float, rsdsr: float, cr: float) -> dict[str, FieldParams]:
    """Thesis Table 1 for primary sensor range ``psr``, obstacle detector range ``odsr``,
    robot separation detector range ``rsdsr`` and communication range ``cr`` (all m).

    Environment monitor's printed F2 "2..0" is read as 2.0. Communication's and target
    reaching's F3 are 20 (= F2) where the table prints 0 (docs/thesis-notes.md). A TRP reaches
    workers up to CR from the manager, whose subtask lies up to PSR + the subtask spread beyond
    it, and with F3 = 0 a worker acknowledged more than CR − 2 m from its subtask is never
    drawn to it. Target reaching "generated a motion motor control input whenever a target is
    detected" (§6.3), and targets are detected up to PSR: with F3 = 0 a target seen 8-10 m away
    pulls nothing, the robot wanders on and, with a long coverage memory, does not come back.
    """
    return {
        "target_reaching": ordered(50.0, 20.0, 20.0, 2.0, psr - 2.5, psr - 2.0),
        "obstacle_repulsive": ordered(100.0, 5.0, 0.0, 1.0, odsr - 1.5, odsr - 1.0),
        "obstacle_tangential": ordered(10.0, 1.0, 0.0, 1.0, odsr / 2 - 1.5, odsr / 2 - 1.0),
        "robot_separation": ordered(40.0, 11.0, 10.0, 2.0, rsdsr - 2.5, rsdsr - 2.0),
        "heuristic_wander": FieldParams(40.0),
        "adaptive_wander": FieldParams(40.0),
        "communication": ordered(50.0, 20.0, 20.0, 2.0, cr - 2.5, cr - 2.0),
        "environment_monitor": FieldParams(40.0, 2.0, 0.0, 2.0, 3.8, 4.0),
    }


def with_overrides(base: dict[str, FieldParams], overrides: Iterable) -> dict[str, FieldParams]:
    """Apply scenario ``behaviors.fields`` overrides (objects with ``behavior`` and optional
    ``f1``…``x3``) on top of ``base``; raises ValueError for an inconsistent result."""
    out = dict(base)
    for ov in overrides:
        old = out[ov.behavior]
        changes = {
            k: getattr(ov, k)
            for k in ("f1", "f2", "f3", "x1", "x2", "x3")
            if getattr(ov, k) is not None
        }
        out[ov.behavior] = dataclasses.replace(old, **changes)
    return out


def vector_length(v: np.ndarray) -> float:
    """Length of one small float vector ``v`` (m), bit for bit ``float(np.linalg.norm(v))``
    (the same dot product and square root) without its per-call overhead."""
    return math.sqrt(float(v.dot(v)))


def point_distances(diff: np.ndarray) -> np.ndarray:
    """Row lengths (k,) m of ``diff`` (k, 3): the same arithmetic as
    ``np.linalg.norm(diff, axis=1)`` without its per-call overhead."""
    return np.sqrt(np.add.reduce(diff * diff, axis=1))


def summed_forces(
    starts: Sequence[int], diff: np.ndarray, dist: np.ndarray, p: FieldParams
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Each of n robots' summed field Σ_j |F|(dist_j)·diff_j/dist_j over its own rows.

    Robot ``i`` owns the rows of ``diff`` (P, 3) m (lengths ``dist`` (P,) m) from
    ``starts[i]`` up to the next robot's start (``starts`` increasing, every robot owning at
    least one row: :func:`row_starts`). Rows of length ≤ 1e-9 m (a point at the robot's own
    position) contribute nothing. Returns the forces (n, 3), whether each robot feels the field
    (any |F| positive) (n,) bool, and each robot's nearest distance (n,) m. A robot's rows are
    added in order, so its answer does not depend on the other robots'.
    """
    mag = _magnitude_array(dist, p)
    scale = np.divide(mag, dist, out=np.zeros(len(dist)), where=dist > 1e-9)
    forces = np.add.reduceat(diff * scale[:, None], starts, axis=0)
    felt = np.maximum.reduceat(mag, starts) > 0.0
    return forces, felt, np.minimum.reduceat(dist, starts)


def row_starts(counts: Sequence[int]) -> list[int]:
    """Index of each robot's first row when robot ``i`` owns ``counts[i]`` consecutive rows."""
    return [0, *itertools.accumulate(counts[:-1])]
