"""The potential-field force law of thesis eq. (1) and the Table 1 parameter sets.

Every external behavior turns a distance X (m) into a unitless force magnitude |F| with four
regions (§3.2.2.10, Fig 15): R1 constant F1 for X < x1; R2 = m/X² + n falling from F1 at x1 to
F2 at x2; R3 linear from F2 at x2 to F3 at x3; R4 constant F3 beyond x3.

The R2 coefficients in the printed eq. (1) are garbled; solving m/x1² + n = F1 and
m/x2² + n = F2 gives m = (F1 − F2)·x1²·x2² / (x2² − x1²) and n = F1 − (F1 − F2)·x2²/(x2² − x1²),
which is what the printed form means (its denominators read x1²x2² where x2² − x1² belongs).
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

    def magnitude(self, x: np.ndarray | float) -> np.ndarray:
        """|F| of eq. (1) at distance(s) ``x`` (m); same shape as ``x``."""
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
    """Eq. (1): the force magnitude at distance(s) ``x`` (m) for parameters ``p``."""
    x = np.asarray(x, dtype=float)
    out = np.full(x.shape, p.f3, dtype=float)
    r1 = x < p.x1
    out[r1] = p.f1
    if p.x2 > p.x1:
        r2 = (x >= p.x1) & (x < p.x2)
        if np.any(r2):
            if math.isinf(p.x2):
                out[r2] = p.f2  # R2 reaching to infinity: limit of m/X² + n is n = F2
            else:
                d = p.x2**2 - p.x1**2
                m = (p.f1 - p.f2) * p.x1**2 * p.x2**2 / d
                n = p.f1 - (p.f1 - p.f2) * p.x2**2 / d
                out[r2] = m / x[r2] ** 2 + n
    if p.x3 > p.x2 and not math.isinf(p.x2):
        r3 = (x >= p.x2) & (x < p.x3)
        if np.any(r3):
            if math.isinf(p.x3):
                out[r3] = p.f2
            else:
                slope = (p.f2 - p.f3) / (p.x2 - p.x3)
                out[r3] = slope * x[r3] + p.f2 - slope * p.x2
    return out


def table1(psr: float, odsr: float, rsdsr: float, cr: float) -> dict[str, FieldParams]:
    """Thesis Table 1 for primary sensor range ``psr``, obstacle detector range ``odsr``,
    robot separation detector range ``rsdsr`` and communication range ``cr`` (all m).

    Environment monitor's printed F2 "2..0" is read as 2.0.
    """
    return {
        "target_reaching": ordered(50.0, 20.0, 0.0, 2.0, psr - 2.5, psr - 2.0),
        "obstacle_repulsive": ordered(100.0, 5.0, 0.0, 1.0, odsr - 1.5, odsr - 1.0),
        "obstacle_tangential": ordered(10.0, 1.0, 0.0, 1.0, odsr / 2 - 1.5, odsr / 2 - 1.0),
        "robot_separation": ordered(40.0, 11.0, 10.0, 2.0, rsdsr - 2.5, rsdsr - 2.0),
        "heuristic_wander": FieldParams(40.0),
        "adaptive_wander": FieldParams(40.0),
        "communication": ordered(50.0, 20.0, 0.0, 2.0, cr - 2.5, cr - 2.0),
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


def field_force(
    origin: np.ndarray, points: np.ndarray, p: FieldParams, attract: bool
) -> tuple[np.ndarray, np.ndarray]:
    """Sum of per-point eq. (1) forces on a robot at ``origin`` (3,) from ``points`` (k, 3) m.

    Each point contributes its unit direction (towards the point if ``attract``, away from it
    otherwise) times |F| at its distance (§3.2.3.2: "linear combination of each particle
    force"). Returns the summed force (3,) and the distances (k,). Points at the robot's own
    position contribute nothing.
    """
    pts = np.asarray(points, dtype=float).reshape(-1, 3)
    if len(pts) == 0:
        return np.zeros(3), np.zeros(0)
    diff = pts - origin if attract else origin - pts
    dist = np.linalg.norm(diff, axis=1)
    mag = force_magnitude(dist, p)
    with np.errstate(invalid="ignore", divide="ignore"):
        scale = np.where(dist > 1e-9, mag / np.where(dist > 1e-9, dist, 1.0), 0.0)
    return scale @ diff, dist
