"""Obstacle avoidance's repulsive field per obstacle (thesis §3.2.2.2, §3.2.3.2), compiled by
numba: every robot's particles split into obstacles and each obstacle's push, one pass over
the particles.

Robot ``r``'s particles (the hit points of its obstacle sensor's fan of ``rays`` rays, a full
circle, in ray order) are split into obstacles wherever two successive particles lie farther
apart than the larger of ``gap`` m and 1.5 times the distance between neighbouring rays at
the farther particle's range (so a surface met up to ~48° off its normal stays one obstacle
whatever the fan's resolution; a ray that passes between two obstacles splits them). The
last particle of a fan closes the circle with its first: an obstacle that wraps round the
fan's start takes its first index, and its later index stays unused. Indices count 0, 1, …
over all robots' obstacles in particle order.

Each obstacle pushes its robot along the normalised sum of its particles' forces
Σ |F|(d_i) ``diff_i / d_i`` (away from each particle, nearer ones weighing more), with the
magnitude eq. (1) gives at its nearest particle, so an obstacle pushes as hard however many
rays hit it (F = f_rep1 |F|rep1 + f_rep2 |F|rep2 + …, §3.2.3.2). Eq. (1) itself is
:func:`controllers.fields.force_magnitude`'s, taken before. The sums run in particle order
and obstacle order from 0.0 and the lengths add their squares in x, y, z order, as numpy's
``bincount`` and ``add.reduce`` did in the array version, so the forces are bit for bit
those.
"""

from __future__ import annotations

import math

import numba
import numpy as np

__all__ = ["obstacle_field", "ray_spacing"]


def ray_spacing(rays: int) -> float:
    """1.5 × the chord between neighbouring rays of a ``rays``-ray full-circle fan, per m of
    range."""
    return 3.0 * math.sin(math.pi / rays)


@numba.njit(cache=True, nogil=True)
def obstacle_field(
    points_xy: np.ndarray,
    starts: np.ndarray,
    counts: np.ndarray,
    robots_xy: np.ndarray,
    diff: np.ndarray,
    dist: np.ndarray,
    mag: np.ndarray,
    gap: float,
    spacing: float,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The obstacles and repulsive forces of k robots (see the module docstring): robot ``r``
    at ``robots_xy[r]`` (k, 2) m owns particles ``starts[r]`` … ``starts[r] + counts[r] − 1``
    (each ≥ 1) of ``points_xy`` (P, 2) m, whose vectors to the robot are ``diff`` (P, 3) m,
    of lengths ``dist`` (P,) m and field magnitudes ``mag`` (P,); ``spacing`` is
    :func:`ray_spacing` of the fan. Returns each particle's obstacle index (P,), each
    robot's repulsive force (k, 3) and whether it feels it (k,), its nearest particle's
    distance (k,) m and that particle's index among its own (k,), the first of equals."""
    k = starts.shape[0]
    p = points_xy.shape[0]
    group = np.empty(p, dtype=np.intp)
    label = -1
    for r in range(k):  # split each fan into obstacles, round its circle
        s, c = starts[r], counts[r]
        ox, oy = robots_xy[r, 0], robots_xy[r, 1]
        first_label = label + 1
        joined = linked_last = False
        for j in range(s, s + c):
            nxt = j + 1 if j + 1 < s + c else s
            ax, ay = points_xy[j, 0] - ox, points_xy[j, 1] - oy
            bx, by = points_xy[nxt, 0] - ox, points_xy[nxt, 1] - oy
            far = max(math.sqrt(ax * ax + ay * ay), math.sqrt(bx * bx + by * by))
            sx, sy = points_xy[nxt, 0] - points_xy[j, 0], points_xy[nxt, 1] - points_xy[j, 1]
            linked = math.sqrt(sx * sx + sy * sy) <= max(gap, spacing * far)
            if j == s or not joined:
                label += 1
            group[j] = label
            joined = linked
            linked_last = linked
        if label != first_label and linked_last:  # the last obstacle wraps round to the first
            for j in range(s + c - 1, s - 1, -1):
                if group[j] != label:
                    break
                group[j] = first_label
    groups = 0
    for j in range(p):
        groups = max(groups, group[j] + 1)
    direction = np.zeros((groups, 3))
    strongest = np.zeros(groups)
    whose = np.zeros(groups, dtype=np.intp)
    nearest = np.empty(k)
    first = np.empty(k, dtype=np.intp)
    for r in range(k):
        s, c = starts[r], counts[r]
        best, at = math.inf, 0
        for j in range(s, s + c):
            g = group[j]
            d = dist[j]
            w = mag[j] / d if d > 1e-9 else 0.0
            direction[g, 0] += diff[j, 0] * w
            direction[g, 1] += diff[j, 1] * w
            direction[g, 2] += diff[j, 2] * w
            strongest[g] = max(strongest[g], mag[j])
            whose[g] = r
            if d < best:
                best, at = d, j - s
        nearest[r], first[r] = best, at
    force = np.zeros((k, 3))
    felt = np.zeros(k, dtype=np.bool_)
    for g in range(groups):  # obstacle order; an unused index adds zeros to robot 0
        dx, dy, dz = direction[g, 0], direction[g, 1], direction[g, 2]
        length = math.sqrt(dx * dx + dy * dy + dz * dz)
        scale = strongest[g] / length if length > 1e-12 else 0.0
        r = whose[g]
        force[r, 0] += dx * scale
        force[r, 1] += dy * scale
        force[r, 2] += dz * scale
        if strongest[g] > 0.0:
            felt[r] = True
    return group, force, felt, nearest, first
