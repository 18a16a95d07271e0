"""The square cell grid the maps and the run log share (coverage, obstacle and target maps
of thesis §3.2.3.5, the coverage figures of §6.2): a value type, so that the run log in the
core and the maps in the controllers use one definition."""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np

__all__ = ["GridSpec"]


@dataclass(frozen=True)
class GridSpec:
    """A square grid of ``cells`` × ``cells`` cells of side ``cell`` m over [0, size]² m
    (the last row/column may stick out past ``size``)."""

    size: float
    cell: float

    @functools.cached_property
    def cells(self) -> int:
        """M, cells per side (computed once: every cell lookup needs it)."""
        return max(1, math.ceil(self.size / self.cell - 1e-9))

    @property
    def count(self) -> int:
        """M², the number of cells G_{M×M} (§6.2)."""
        return self.cells**2

    def ij(self, xy: np.ndarray) -> np.ndarray:
        """Integer cell indices (..., 2) of points ``xy`` (..., 2) m, clipped into the grid."""
        idx = np.floor(np.asarray(xy, dtype=float)[..., :2] / self.cell).astype(np.int64)
        np.maximum(idx, 0, out=idx)  # the same as np.clip for integers, without its overhead
        return np.minimum(idx, self.cells - 1, out=idx)

    def index_one(self, v: float) -> int:
        """Cell index floor(v / cell) of one coordinate ``v`` m, clipped into [0, M − 1]."""
        top = self.cells - 1
        i = math.floor(v / self.cell)
        return 0 if i < 0 else (top if i > top else i)

    def center_one(self, i: int, j: int) -> tuple[float, float]:
        """:meth:`center` of one cell (i, j), in float arithmetic (the same operations)."""
        cell, size = self.cell, self.size
        x, y = i * cell, j * cell
        return 0.5 * (x + min(x + cell, size)), 0.5 * (y + min(y + cell, size))

    def flat_one(self, x: float, y: float) -> int:
        """:meth:`flat` of one point (x, y) m, in float arithmetic (the same floor(x / cell))."""
        m = self.cells
        top = m - 1
        i = math.floor(x / self.cell)
        j = math.floor(y / self.cell)
        i = 0 if i < 0 else (top if i > top else i)  # min(max(i, 0), top), without the calls
        j = 0 if j < 0 else (top if j > top else j)
        return i * m + j

    def flat(self, xy: np.ndarray) -> np.ndarray:
        """Flat cell index i·M + j of points ``xy`` (..., 2)."""
        ij = self.ij(xy)
        return ij[..., 0] * self.cells + ij[..., 1]

    def center(self, ij: np.ndarray) -> np.ndarray:
        """Centre (..., 2) m of the part of cells ``ij`` (..., 2) inside the region."""
        lo = np.asarray(ij, dtype=float) * self.cell
        return 0.5 * (lo + np.minimum(lo + self.cell, self.size))
