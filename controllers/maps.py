"""Time-varying grid maps of adaptive wander (thesis §3.2.3.5): coverage, obstacle and target maps.

Each map is an M × M grid over the region [0, size]² m. The thesis keeps a linked list of
(time, position) entries per cell and counts a cell by the list's length; an entry is deleted
once T_curr − T_entry > TO. Here all entries of a map live in one time-ordered buffer (times
only grow), with a per-cell count array: adding is O(1), expiry pops from the front, so a tick
costs the same however full the map is. Memory is reported as live entries × bytes per entry.

Cells: coverage and target maps 2ρ·PSR, obstacle map 2ρ·ODSR (ρ = 0.8). Timeouts: TO_cov,
TO_obs = 1.5·TO_cov, TO_tar = TO_cov/4 (unless configured).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class GridSpec:
    """A square grid of ``cells`` × ``cells`` cells of side ``cell`` m over [0, size]² m
    (the last row/column may stick out past ``size``)."""

    size: float
    cell: float

    @property
    def cells(self) -> int:
        """M, cells per side."""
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

    def flat_one(self, x: float, y: float) -> int:
        """:meth:`flat` of one point (x, y) m, in float arithmetic (the same floor(x / cell))."""
        top = self.cells - 1
        i = min(max(math.floor(x / self.cell), 0), top)
        j = min(max(math.floor(y / self.cell), 0), top)
        return i * self.cells + j

    def flat(self, xy: np.ndarray) -> np.ndarray:
        """Flat cell index i·M + j of points ``xy`` (..., 2)."""
        ij = self.ij(xy)
        return ij[..., 0] * self.cells + ij[..., 1]

    def center(self, ij: np.ndarray) -> np.ndarray:
        """Centre (..., 2) m of the part of cells ``ij`` (..., 2) inside the region."""
        lo = np.asarray(ij, dtype=float) * self.cell
        return 0.5 * (lo + np.minimum(lo + self.cell, self.size))


def coverage_grid(size: float, psr: float, rho: float = 0.8) -> GridSpec:
    """Coverage (and target) map grid: cell 2ρ·PSR (§3.2.3.5, Fig 21)."""
    return GridSpec(size, 2.0 * rho * psr)


def obstacle_grid(size: float, odsr: float, rho: float = 0.8) -> GridSpec:
    """Obstacle map grid: cell 2ρ·ODSR (§3.2.3.5, Fig 24)."""
    return GridSpec(size, 2.0 * rho * odsr)


class TimedGridMap:
    """Grid of (time, position) entries that expire after ``timeout`` s (§3.2.3.5).

    ``counts`` (M, M) is the number of live entries per cell (the list lengths). Entries must be
    added in non-decreasing time.
    """

    #: bytes per entry: time (float64) + position (3 × float64)
    ENTRY_BYTES = 32

    def __init__(self, grid: GridSpec, timeout: float, capacity: int = 256) -> None:
        self.grid = grid
        self.timeout = float(timeout)
        self.counts = np.zeros((grid.cells, grid.cells), dtype=np.int64)
        self._flat_counts = self.counts.reshape(-1)
        self._t = np.empty(capacity)
        self._p = np.empty((capacity, 3))
        self._c = np.empty(capacity, dtype=np.int64)
        self._s = 0  # first live entry
        self._e = 0  # one past the last

    @property
    def entries(self) -> int:
        """Number of live entries."""
        return self._e - self._s

    @property
    def memory_bytes(self) -> int:
        """Memory of the live entries in bytes (``entries`` × ``ENTRY_BYTES``)."""
        return self.entries * self.ENTRY_BYTES

    def _reserve(self, k: int) -> None:
        if self._e + k <= len(self._t):
            return
        live = self.entries
        cap = len(self._t)
        while live + k > cap // 2:
            cap *= 2
        sl = slice(self._s, self._e)
        if cap != len(self._t):
            t, p, c = np.empty(cap), np.empty((cap, 3)), np.empty(cap, dtype=np.int64)
        else:
            t, p, c = self._t, self._p, self._c
        t[:live], p[:live], c[:live] = self._t[sl].copy(), self._p[sl].copy(), self._c[sl].copy()
        self._t, self._p, self._c = t, p, c
        self._s, self._e = 0, live

    def add(self, time: float, positions: np.ndarray) -> None:
        """Add one entry per row of ``positions`` (k, 3) m at ``time`` s."""
        pos = np.asarray(positions, dtype=float).reshape(-1, 3)
        k = len(pos)
        if k == 0:
            return
        if self.entries and time < self._t[self._e - 1]:
            raise ValueError(
                f"entries must be added in time order: {time} < {self._t[self._e - 1]}"
            )
        self._reserve(k)
        if k == 1:
            x, y = pos[0, :2].tolist()
            cells = np.array([self.grid.flat_one(x, y)])
        else:
            cells = self.grid.flat(pos[:, :2])
        e = self._e
        self._t[e : e + k] = time
        self._p[e : e + k] = pos
        self._c[e : e + k] = cells
        self._e = e + k
        if k == 1:
            self._flat_counts[cells[0]] += 1
        else:
            np.add.at(self._flat_counts, cells, 1)

    def add_per_cell(self, time: float, positions: np.ndarray) -> None:
        """Add one entry per cell touched by ``positions`` (k, 3), at the mean of its points
        (the obstacle map's record of "obstacle seen in this cell at this time")."""
        pos = np.asarray(positions, dtype=float).reshape(-1, 3)
        if len(pos) == 0:
            return
        cells = self.grid.flat(pos[:, :2])
        if (cells == cells[0]).all():  # the common case: every point in one cell
            self.add(time, pos.sum(axis=0, keepdims=True) / len(pos))  # = the add.at sum below
            return
        uniq, inv = np.unique(cells, return_inverse=True)
        sums = np.zeros((len(uniq), 3))
        np.add.at(sums, inv, pos)
        self.add(time, sums / np.bincount(inv)[:, None])

    def expire(self, now: float) -> int:
        """Delete entries with ``now − time > timeout``; returns how many were deleted."""
        s, e = self._s, self._e
        if s == e or not now - float(self._t[s]) > self.timeout:
            return 0  # nothing live, or the oldest entry is still fresh (the common case)
        t = self._t[s:e]
        k = int(np.searchsorted(t, now - self.timeout, side="left"))
        while k < len(t) and now - t[k] > self.timeout:  # exact rule at float boundaries
            k += 1
        while k > 0 and not now - t[k - 1] > self.timeout:
            k -= 1
        if k:
            np.subtract.at(self._flat_counts, self._c[s : s + k], 1)
            self._s = s + k
            if self._s == self._e:
                self._s = self._e = 0
        return k

    def live(self) -> tuple[np.ndarray, np.ndarray]:
        """Copies of the live entries: times (n,) s and positions (n, 3) m."""
        sl = slice(self._s, self._e)
        return self._t[sl].copy(), self._p[sl].copy()

    def occupied(self) -> np.ndarray:
        """Boolean (M, M): cells with at least one live entry."""
        return self.counts > 0

    def fraction_occupied(self) -> float:
        """Occupied cells / all cells, C = c_n / G_{M×M} (§6.2) over the live entries."""
        return float(np.count_nonzero(self.counts)) / self.counts.size


class WanderMaps:
    """One robot's coverage, obstacle and target maps, plus the short-window coverage map its
    coverage fitness is computed from (Table 12: entries kept 80 s).

    ``update`` records the robot position, detected obstacle particles and target positions
    every ``update_period`` s and expires old entries.
    """

    def __init__(self, size: float, psr: float, odsr: float, maps_cfg) -> None:
        rho = maps_cfg.rho
        self.coverage = TimedGridMap(coverage_grid(size, psr, rho), maps_cfg.coverage_timeout)
        self.obstacle = TimedGridMap(obstacle_grid(size, odsr, rho), maps_cfg.to_obs)
        self.target = TimedGridMap(coverage_grid(size, psr, rho), maps_cfg.to_tar)
        self.fitness_coverage = TimedGridMap(
            coverage_grid(size, psr, rho), maps_cfg.fitness_coverage_timeout
        )
        self.update_period = maps_cfg.update_period
        self._next = -math.inf
        self._maps = (self.coverage, self.obstacle, self.target, self.fitness_coverage)

    def update(
        self,
        time: float,
        position: np.ndarray,
        obstacle_points: np.ndarray,
        target_points: np.ndarray,
    ) -> bool:
        """Record this tick's data if an update is due (returns True then); always expire."""
        due = time >= self._next - 1e-9
        if due:
            self._next = time + self.update_period
            pos = np.asarray(position, dtype=float).reshape(1, 3)
            self.coverage.add(time, pos)
            self.fitness_coverage.add(time, pos)
            self.obstacle.add_per_cell(time, obstacle_points)
            self.target.add_per_cell(time, target_points)
        for m in self._maps:
            m.expire(time)
        return due

    def all(self) -> dict[str, TimedGridMap]:
        """The maps by name."""
        return {
            "coverage": self.coverage,
            "obstacle": self.obstacle,
            "target": self.target,
            "fitness_coverage": self.fitness_coverage,
        }

    def memory(self) -> dict[str, tuple[int, int]]:
        """Per map: (entries, bytes) now (Figs 25, 63)."""
        return {k: (m.entries, m.memory_bytes) for k, m in self.all().items()}
