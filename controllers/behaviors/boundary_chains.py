"""Step 2 of the tangential field (§3.2.3.2), compiled by numba: each robot's boundary points
around its nearest particle.

A robot's particles are chained to its nearest one through links of at most ``gap`` m (so a
second obstacle is not mixed in); of the particles nearest to it, the first ``n`` so chained,
nearest first, are the boundary points the cubic is fitted through. The chain is a
breadth-first search per robot, a loop numpy can only express as repeated (robots, m, m)
matrix products; compiled, it is one pass over each robot's particles. The distances are
numpy's arithmetic (no fused multiply-add) and the sort is stable, so the points are those the
array version chose, in the same order.
"""

from __future__ import annotations

import math

import numba
import numpy as np


@numba.njit(cache=True, nogil=True)
def boundary_chains(
    points_xy: np.ndarray,
    starts: np.ndarray,
    counts: np.ndarray,
    nearest: np.ndarray,
    n: int,
    gap: float,
) -> tuple[np.ndarray, np.ndarray]:
    """Boundary points of k robots: robot ``r``'s particles are rows ``starts[r]`` …
    ``starts[r] + counts[r] − 1`` of ``points_xy`` (P, 2) m, its nearest one the
    ``nearest[r]``-th of them. Of its max(4n, n + 1) particles nearest (horizontally) to that
    one (ties in particle order), those linked to it through particles at most ``gap`` m
    apart: the first ``n``, nearest first, as indices among the robot's particles (``index``
    (k, n), −1 after the last) and how many (``found`` (k,))."""
    k = starts.shape[0]
    index = np.full((k, n), -1, dtype=np.intp)
    found = np.zeros(k, dtype=np.intp)
    reach = max(4 * n, n + 1)
    for r in range(k):
        s, c = starts[r], counts[r]
        x0, y0 = points_xy[s + nearest[r], 0], points_xy[s + nearest[r], 1]
        d0 = np.empty(c)
        for j in range(c):
            dx = points_xy[s + j, 0] - x0
            dy = points_xy[s + j, 1] - y0
            d0[j] = math.sqrt(dx * dx + dy * dy)
        order = np.argsort(d0, kind="mergesort")[: min(c, reach)]
        m = order.shape[0]
        member = np.zeros(m, dtype=np.bool_)
        queue = np.empty(m, dtype=np.intp)
        member[0] = True  # order[0]: the nearest particle (or one at its place)
        queue[0] = 0
        head, tail = 0, 1
        while head < tail:  # breadth first: the chain's members, in any order
            a = queue[head]
            head += 1
            ax, ay = points_xy[s + order[a], 0], points_xy[s + order[a], 1]
            for b in range(m):
                if not member[b]:
                    dx = ax - points_xy[s + order[b], 0]
                    dy = ay - points_xy[s + order[b], 1]
                    if math.sqrt(dx * dx + dy * dy) <= gap:
                        member[b] = True
                        queue[tail] = b
                        tail += 1
        got = 0
        for a in range(m):  # the first n members, nearest first
            if member[a] and got < n:
                index[r, got] = order[a]
                got += 1
        found[r] = got
    return index, found
