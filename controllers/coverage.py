"""Coverage metric of thesis §6.2: C = c_n / G_{M×M}, covered cells over all cells.

The grid is the coverage map's (cell 2ρ·PSR, ρ = 0.8 over the [0, size]² region); a cell is
covered once a robot has been in it. Coverage is kept per robot and for the team (a cell covered
by any robot), and can be sampled over time.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from mjswarm.grid import GridSpec


class CoverageMeter:
    """Cells ever visited by each of ``n_robots`` robots on ``grid``."""

    def __init__(self, grid: GridSpec, n_robots: int) -> None:
        self.grid = grid
        self.visited = np.zeros((n_robots, grid.count), dtype=bool)

    def update(self, positions: np.ndarray) -> None:
        """Mark the cells under the robots' ``positions`` (n_robots, ≥2) m as covered."""
        cells = self.grid.flat(np.asarray(positions, dtype=float)[:, :2])
        self.visited[np.arange(len(cells)), cells] = True

    def robot(self) -> np.ndarray:
        """Coverage C of each robot (n_robots,), in [0, 1]."""
        return self.visited.sum(axis=1) / self.grid.count

    def team(self) -> float:
        """Coverage C of the team: cells covered by at least one robot over all cells."""
        return float(self.visited.any(axis=0).sum()) / self.grid.count


def time_to_coverage(times: Sequence[float], coverage: Sequence[float], level: float) -> float:
    """First time (s) at which the sampled ``coverage`` reaches ``level``; inf if never."""
    c = np.asarray(coverage, dtype=float)
    hit = np.flatnonzero(c >= level - 1e-12)
    return float(np.asarray(times, dtype=float)[hit[0]]) if len(hit) else float("inf")
