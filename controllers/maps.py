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

import numpy as np

from mjswarm.grid import GridSpec


def coverage_grid(size: float, psr: float, rho: float = 0.8) -> GridSpec:
    """Coverage (and target) map grid: cell 2ρ·PSR (§3.2.3.5, Fig 21)."""
    return GridSpec(size, 2.0 * rho * psr)


def obstacle_grid(size: float, odsr: float, rho: float = 0.8) -> GridSpec:
    """Obstacle map grid: cell 2ρ·ODSR (§3.2.3.5, Fig 24)."""
    return GridSpec(size, 2.0 * rho * odsr)


class TimedGridMap:
    """Grid of (time, position) entries that expire after ``timeout`` s (§3.2.3.5).

    ``counts`` (M, M) is the number of live entries per cell (the list lengths). Entries must be
    added in non-decreasing time. ``counts`` is kept by :meth:`add`, :meth:`add_per_cell` and
    :meth:`expire` together with a tally of the occupied cells (what
    :meth:`fraction_occupied` reads): change it only through them.
    """

    #: bytes per entry: time (float64) + position (3 × float64)
    ENTRY_BYTES = 32

    def __init__(self, grid: GridSpec, timeout: float, capacity: int = 256) -> None:
        self.grid = grid
        self.timeout = float(timeout)
        self.counts = np.zeros((grid.cells, grid.cells), dtype=np.int64)
        self._flat_counts = self.counts.reshape(-1)
        self._occupied = 0  # cells with a live entry (count > 0)
        self._t = np.empty(capacity)
        self._p = np.empty((capacity, 3))
        self._c = np.empty(capacity, dtype=np.int64)
        self._s = 0  # first live entry
        self._e = 0  # one past the last
        self._oldest = math.inf  # time (s) of the first live entry, as a float
        self._newest = -math.inf  # time (s) of the last entry added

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

    def _check_order(self, time: float) -> None:
        """Raise ValueError when ``time`` s is before the last entry's."""
        if self._e > self._s and time < self._newest:
            raise ValueError(f"entries must be added in time order: {time} < {self._newest}")

    def _bump(self, cells: list[int], step: int) -> None:
        """Add ``step`` (±1) to the counts of flat ``cells``, keeping the occupied tally."""
        fc = self._flat_counts
        for cell in cells:
            before = fc.item(cell)
            fc[cell] = before + step
            self._occupied += (before + step > 0) - (before > 0)

    def add_point(self, time: float, x: float, y: float, z: float) -> None:
        """Add one entry at position (x, y, z) m at ``time`` s (:meth:`add` of one row, in
        float arithmetic)."""
        time = float(time)
        self._check_order(time)
        self._reserve(1)
        e = self._e
        if e == self._s:
            self._oldest = time  # the map was empty
        cell = self.grid.flat_one(x, y)
        self._t[e] = time
        self._p[e] = (x, y, z)
        self._c[e] = cell
        self._e = e + 1
        self._newest = time
        self._bump((cell,), 1)

    def add(self, time: float, positions: np.ndarray) -> None:
        """Add one entry per row of ``positions`` (k, 3) m at ``time`` s."""
        pos = np.asarray(positions, dtype=float).reshape(-1, 3)
        k = len(pos)
        if k == 0:
            return
        if k == 1:
            self.add_point(time, *pos[0].tolist())
            return
        time = float(time)
        self._check_order(time)
        self._reserve(k)
        cells = self.grid.flat(pos[:, :2])
        e = self._e
        if e == self._s:
            self._oldest = time
        self._t[e : e + k] = time
        self._p[e : e + k] = pos
        self._c[e : e + k] = cells
        self._e = e + k
        self._newest = time
        self._bump(cells.tolist(), 1)

    def add_per_cell(self, time: float, positions: np.ndarray) -> None:
        """Add one entry per cell touched by ``positions`` (k, 3), at the mean of its points
        (the obstacle map's record of "obstacle seen in this cell at this time").

        Cells are added in increasing flat index; each mean is the left-to-right sum of the
        cell's points (from 0.0) over their number, in float arithmetic.
        """
        pos = np.asarray(positions, dtype=float).reshape(-1, 3)
        if len(pos) == 0:
            return
        flat_one = self.grid.flat_one
        sums: dict[int, list[float]] = {}  # cell -> [Σx, Σy, Σz, n]
        for x, y, z in pos.tolist():
            cell = flat_one(x, y)
            acc = sums.get(cell)
            if acc is None:
                acc = sums[cell] = [0.0, 0.0, 0.0, 0]
            acc[0] += x
            acc[1] += y
            acc[2] += z
            acc[3] += 1
        for cell in sorted(sums):
            sx, sy, sz, n = sums[cell]
            self.add_point(time, sx / n, sy / n, sz / n)

    def expire(self, now: float) -> int:
        """Delete entries with ``now − time > timeout``; returns how many were deleted."""
        s, e = self._s, self._e
        if s == e or not now - self._oldest > self.timeout:
            return 0  # nothing live, or the oldest entry is still fresh (the common case)
        t = self._t
        k = s + 1  # entries are time-ordered: delete the run of stale ones from the front
        while k < e and now - t.item(k) > self.timeout:
            k += 1
        self._bump(self._c[s:k].tolist(), -1)
        if k == e:
            self._s = self._e = 0
        else:
            self._s = k
            self._oldest = t.item(k)
        return k - s

    def live(self) -> tuple[np.ndarray, np.ndarray]:
        """Copies of the live entries: times (n,) s and positions (n, 3) m."""
        sl = slice(self._s, self._e)
        return self._t[sl].copy(), self._p[sl].copy()

    def live_cells(self) -> np.ndarray:
        """Copy of the flat cell index i·M + j (n,) of each live entry, in :meth:`live` order."""
        return self._c[self._s : self._e].copy()

    def occupied(self) -> np.ndarray:
        """Boolean (M, M): cells with at least one live entry."""
        return self.counts > 0

    def fraction_occupied(self) -> float:
        """Occupied cells / all cells, C = c_n / G_{M×M} (§6.2) over the live entries."""
        return float(self._occupied) / self.counts.size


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
            x, y, z = np.asarray(position, dtype=float).reshape(3).tolist()
            self.coverage.add_point(time, x, y, z)
            self.fitness_coverage.add_point(time, x, y, z)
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
