"""Obstacle avoidance behavior (thesis §3.2.2.2, §3.2.3.2): repulsive plus tangential field.

Repulsive: every detected obstacle particle (``Perception.obstacle_points``) pushes the robot
away along (P_R − P_O)/|P_R − P_O| with the eq. (1) magnitude at its distance; the behavior's
repulsive force is their sum ("linear combination of each particle force"), each particle
weighted by ``REFERENCE_RAYS / rays`` for a sensor fan of ``rays`` rays. The weight keeps the
field of a given obstacle the same whatever the fan's resolution: more rays sample the
obstacle more finely instead of pushing harder (thesis-notes); with the default 32-ray fan
the weight is 1.

Tangential, the algorithm of §3.2.3.2:

1. the nearest particle O_nearest;
2. N boundary points of the same obstacle around it: particles chained to O_nearest by gaps of at
   most ``gap`` m (so a second obstacle is not mixed in), the N nearest of them;
3. the 3rd-order least-squares polynomial through them, fitted in a frame centred on O_nearest
   with its abscissa across the robot–O_nearest line (degree lowered when fewer than 4 points);
4. the point on it: O_nearest itself;
5. the surface through it: the vertical plane containing the curve's tangent there;
6. the tangential direction: the robot's heading projected onto that surface (horizontal part),
   not renormalised, so it fades when the robot faces the obstacle head-on.
"""

from __future__ import annotations

import math

import numpy as np

from controllers.behaviors.base import QUIET, Behavior, BehaviorOutput, Stimulus
from controllers.fields import FieldParams, field_response, vector_length

#: Obstacle-sensor fan size the repulsive field is calibrated for (one particle per 11.25°).
REFERENCE_RAYS = 32


def boundary_points(points_xy: np.ndarray, nearest: int, n: int, gap: float) -> np.ndarray:
    """Indices of up to ``n`` particles on the boundary around particle ``nearest``: those linked
    to it through chains of particles at most ``gap`` m apart, nearest first (step 2).

    Only the ``max(4n, n + 1)`` particles nearest to ``nearest`` are chained. Plain floats: with
    the usual 10-30 particles a search over lists is several times cheaper than numpy's pairwise
    link matrix, and the distances are the same floating-point operations (|Δ| = √(Δx² + Δy²)).
    """
    xs, ys = points_xy.T.tolist()
    x0, y0 = xs[nearest], ys[nearest]
    d0 = [math.sqrt((x - x0) * (x - x0) + (y - y0) * (y - y0)) for x, y in zip(xs, ys, strict=True)]
    order = sorted(range(len(d0)), key=d0.__getitem__)[: max(4 * n, n + 1)]  # stable, as argsort
    pts = [(xs[i], ys[i]) for i in order]
    member = [True] + [False] * (len(order) - 1)  # order[0]: the nearest particle itself
    frontier = [pts[0]]
    unlinked = list(range(1, len(order)))
    while frontier and unlinked:
        xi, yi = frontier.pop()
        still = []
        for j in unlinked:
            dx, dy = xi - pts[j][0], yi - pts[j][1]
            if math.sqrt(dx * dx + dy * dy) <= gap:
                member[j] = True
                frontier.append(pts[j])
            else:
                still.append(j)
        unlinked = still
    return np.array([i for i, m in zip(order, member, strict=True) if m][:n], dtype=np.intp)


def boundary_tangent(points_xy: np.ndarray, robot_xy: np.ndarray) -> np.ndarray:
    """Unit tangent (2,) at ``points_xy[0]`` of the least-squares cubic through ``points_xy``
    (k, 2), fitted in the frame whose ordinate points from ``points_xy[0]`` to the robot."""
    p0 = points_xy[0]
    v = robot_xy - p0
    nv = vector_length(v)
    v = v / nv if nv > 1e-9 else np.array([0.0, 1.0])
    vx, vy = v.tolist()
    u = np.array([vy, -vx])
    rel = points_xy - p0
    a, b = rel @ u, rel @ v
    slope = 0.0
    xs = a.tolist()
    spread = _spread(xs)
    if len(xs) >= 2 and spread > 1e-6:
        deg = min(3, len(xs) - 1)
        scale = spread
        coef, *_ = np.linalg.lstsq(_vander([x / scale for x in xs], deg), b, rcond=None)
        slope = float(coef[1]) / scale  # d b / d a at a = 0
    t = u + slope * v
    return t / vector_length(t)


def _spread(xs: list[float]) -> float:
    """``np.ptp`` of the floats ``xs``: max − min (0 when empty, NaN when one is NaN)."""
    if not xs:
        return 0.0
    if any(x != x for x in xs):
        return math.nan
    return max(xs) - min(xs)


def _vander(xs: list[float], deg: int) -> np.ndarray:
    """``np.vander(xs, deg + 1, increasing=True)`` (k, deg + 1) built from floats: columns
    1, x, x·x, x·x·x (the same products, in the same order, as numpy's)."""
    return np.array([[1.0, x, x * x, x * x * x][: deg + 1] for x in xs])


def tangential_direction(tangent_xy: np.ndarray, heading: np.ndarray) -> np.ndarray:
    """Heading (3,) projected onto the vertical surface containing ``tangent_xy`` (steps 5-6):
    its horizontal part (d·t)·t, length |d·t| ≤ 1."""
    t = np.array([tangent_xy[0], tangent_xy[1], 0.0])
    return float(np.dot(heading, t)) * t


class ObstacleAvoidance(Behavior):
    """Repulsive + tangential obstacle avoidance force (Table 1: two parameter sets).

    ``rays`` is the number of rays in the robot's obstacle-sensor fan (``sensors.obstacle_rays``).
    """

    name = "obstacle_avoidance"

    def __init__(
        self,
        repulsive: FieldParams,
        tangential: FieldParams,
        n_points: int = 7,
        gap: float = 1.0,
        rays: int = REFERENCE_RAYS,
    ) -> None:
        self.repulsive = repulsive
        self.tangential = tangential
        self.n_points = n_points
        self.gap = gap
        self.weight = REFERENCE_RAYS / rays

    def respond(self, stimulus: Stimulus) -> BehaviorOutput:
        p = stimulus.perception
        pts = p.obstacle_points
        if len(pts) == 0:
            return QUIET
        f_rep, dist, rep_on = field_response(p.position, pts, self.repulsive, attract=False)
        if self.weight != 1.0:
            f_rep = self.weight * f_rep
        i = int(dist.argmin())
        nearest = float(dist[i])
        mag_tan = self.tangential.at(nearest)
        if mag_tan > 0.0:
            idx = boundary_points(pts[:, :2], i, self.n_points, self.gap)
            t = boundary_tangent(pts[idx, :2], p.position[:2])
            f_tan = mag_tan * tangential_direction(t, p.heading)
            force = f_rep + f_tan
            tangential = vector_length(f_tan)
        else:
            force = f_rep + 0.0  # as adding a zero tangential force: −0.0 becomes +0.0
            tangential = 0.0
        info = {"nearest": nearest, "particles": float(len(pts)), "tangential": tangential}
        return BehaviorOutput(force, rep_on or mag_tan > 0.0, info)
