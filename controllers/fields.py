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
so they give the same values bit for bit.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np

INF = math.inf

#: Names of the Table 1 field parameter sets (obstacle avoidance has two: repulsive, tangential).
FIELD_NAMES = (
    "target_reaching",
    "obstacle_repulsive",
    "obstacle_tangential",
    "robot_separation",
    "heuristic_wander",
    "adaptive_wander",
    "communication",
    "environment_monitor",
)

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
    """Eq. (1) on a float array ``x`` (m) with masks, region by region (as :meth:`FieldParams.at`)."""
    out = np.full(x.shape, p._f3)
    out[x < p.x1] = p._f1
    r2 = (x >= p.x1) & (x < p.x2)
    if r2.any():
        out[r2] = p._f2 if p._r2_flat else p._m / x[r2] ** 2 + p._n
    r3 = (x >= p.x2) & (x < p.x3)
    if r3.any():
        out[r3] = p._f2 if p._r3_flat else p._slope * x[r3] + p._f2 - p._slope_x2
    return out


def table1(psr: float, odsr: float, rsdsr: float, cr: float) -> dict[str, FieldParams]:
    """Thesis Table 1 for primary sensor range ``psr``, obstacle detector range ``odsr``,
    robot separation detector range ``rsdsr`` and communication range ``cr`` (all m).

    Environment monitor's printed F2 "2..0" is read as 2.0. Communication's F3 is 20 (= F2)
    where the table prints 0: a TRP reaches workers up to CR from the manager, whose subtask
    lies up to PSR + the subtask spread beyond it, and with F3 = 0 a worker acknowledged more
    than CR − 2 m from its subtask is never drawn to it (docs/thesis-notes.md).
    """
    return {
        "target_reaching": ordered(50.0, 20.0, 0.0, 2.0, psr - 2.5, psr - 2.0),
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


def summed_force(diff: np.ndarray, dist: np.ndarray, p: FieldParams) -> tuple[np.ndarray, bool]:
    """Σ_i |F|(dist_i)·diff_i/dist_i (3,) over the rows of ``diff`` (k, 3) m with lengths
    ``dist`` (k,) m, and whether any |F| is positive (the field is felt). Rows of length
    ≤ 1e-9 m (a point at the robot's own position) contribute nothing."""
    if len(dist) > SMALL:
        mag = _magnitude_array(dist, p)
        safe = dist > 1e-9
        scale = np.where(safe, mag / np.where(safe, dist, 1.0), 0.0)
        return scale @ diff, bool((mag > 0).any())
    at = p.at
    scale = []
    felt = False
    for d in dist.tolist():
        m = at(d)
        felt = felt or m > 0
        scale.append(m / d if d > 1e-9 else 0.0)
    return np.array(scale) @ diff, felt


def summed_forces(
    owner: np.ndarray, n: int, diff: np.ndarray, dist: np.ndarray, p: FieldParams
) -> tuple[np.ndarray, np.ndarray]:
    """:func:`summed_force` for ``n`` robots at once: row ``j`` of ``diff`` (P, 3) m with
    length ``dist[j]`` (P,) m belongs to robot ``owner[j]`` (P,). Returns the forces (n, 3)
    (read-only) and whether each robot feels the field (n,) bool.

    Each robot's rows are added in order starting from 0.0 (``np.bincount``), so a robot's
    force does not depend on which other robots are in the batch.
    """
    mag = _magnitude_array(dist, p)
    safe = dist > 1e-9
    weighted = diff * np.where(safe, mag / np.where(safe, dist, 1.0), 0.0)[:, None]
    forces = np.empty((n, 3))
    for k in range(3):
        forces[:, k] = np.bincount(owner, weighted[:, k], minlength=n)
    forces.flags.writeable = False
    return forces, np.bincount(owner, mag > 0.0, minlength=n) > 0.0


def nearest_distances(dist: np.ndarray, counts: np.ndarray) -> np.ndarray:
    """The smallest of each robot's distances (n,) m: ``dist`` (P,) holds ``counts[i]``
    consecutive entries per robot; inf for a robot with none."""
    out = np.full(len(counts), INF)
    has = counts > 0
    if has.any():
        starts = np.cumsum(counts) - counts
        out[has] = np.minimum.reduceat(dist, starts[has])
    return out


def field_response(
    origin: np.ndarray, points: np.ndarray, p: FieldParams, attract: bool
) -> tuple[np.ndarray, np.ndarray, bool]:
    """:func:`field_force` plus whether any point's |F| is positive (the field is felt)."""
    pts = np.asarray(points, dtype=float)
    if pts.ndim != 2:
        pts = pts.reshape(-1, 3)
    if len(pts) == 0:
        return np.zeros(3), np.zeros(0), False
    diff = pts - origin if attract else origin - pts
    dist = point_distances(diff)
    force, felt = summed_force(diff, dist, p)
    return force, dist, felt


def field_force(
    origin: np.ndarray, points: np.ndarray, p: FieldParams, attract: bool
) -> tuple[np.ndarray, np.ndarray]:
    """Sum of per-point eq. (1) forces on a robot at ``origin`` (3,) from ``points`` (k, 3) m.

    Each point contributes its unit direction (towards the point if ``attract``, away from it
    otherwise) times |F| at its distance (§3.2.3.2: "linear combination of each particle
    force"). Returns the summed force (3,) and the distances (k,). Points at the robot's own
    position contribute nothing.
    """
    force, dist, _ = field_response(origin, points, p, attract)
    return force, dist
