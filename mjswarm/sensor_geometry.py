"""The geometry the sensors share, exact to the bit: Euclidean lengths of many vectors, and the
pairs of robots within a range of each other (the robot detector's candidates).

Lengths in m. Each function returns what the plain numpy or scipy call would, bit for bit, only
cheaper for the sizes the sensors see every tick (``mjswarm.sensors``).
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

# Robots up to which the robot detector pairs them in Python floats (~0.15 µs a pair) rather
# than through a cKDTree (~11-20 µs to build and query at 5 robots; even at ~12).
PAIRS_BY_HAND_UP_TO = 12


def row_norms(v: np.ndarray) -> np.ndarray:
    """Euclidean length of each row of ``v`` (m, 3), bit for bit ``np.linalg.norm(v[j])``.

    A 1-D ``norm`` is the square root of the BLAS dot product of the row with itself, whose
    rounding differs from a plain sum of squares; a stacked (1×3)·(3×1) matmul calls that same
    dot once per row."""
    v = np.ascontiguousarray(v, dtype=float)
    return np.sqrt(np.matmul(v[:, None, :], v[:, :, None])[:, 0, 0])


def last_axis_norms(v: np.ndarray) -> np.ndarray:
    """Euclidean length along the last axis of ``v`` (..., 3): ``np.linalg.norm(v, axis=-1)``
    without its argument handling, the same square root of the same ``add.reduce``."""
    return np.sqrt(np.add.reduce(v * v, axis=-1))


def pairs_within(xy: np.ndarray, r: float) -> np.ndarray:
    """(p, 2) index pairs i < j of the points ``xy`` (n, 2) m at most ``r`` m apart: those of
    ``cKDTree(xy).query_pairs(r)``, in row-major order rather than the tree's (callers sort).

    Up to ``PAIRS_BY_HAND_UP_TO`` points are paired in Python floats; the tree decides when
    any squared distance is within 1e-9 (relative) of r² or not finite, where its own rounding
    could decide otherwise."""
    if len(xy) <= PAIRS_BY_HAND_UP_TO:
        pairs = pairs_by_hand(xy.tolist(), r * r)
        if pairs is not None:
            return pairs
    return cKDTree(xy).query_pairs(r, output_type="ndarray")


def pairs_by_hand(xy: list[list[float]], r2: float) -> np.ndarray | None:
    """(p, 2) pairs i < j of the points ``xy`` (n lists [x, y], m) less than √``r2`` m apart;
    None where a squared distance is not clearly on one side of ``r2`` (m²)."""
    band = 1e-9 * r2
    found = []
    for i, (xi, yi) in enumerate(xy):
        for j in range(i + 1, len(xy)):
            dx, dy = xy[j][0] - xi, xy[j][1] - yi
            d2 = dx * dx + dy * dy
            if not abs(d2 - r2) > band:  # also NaN
                return None
            if d2 < r2:
                found.append((i, j))
    return np.array(found, dtype=np.intp).reshape(-1, 2)
