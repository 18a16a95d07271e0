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

import numpy as np

from controllers.behaviors.base import QUIET, Behavior, BehaviorOutput, Stimulus
from controllers.fields import FieldParams, field_response, vector_length

#: Obstacle-sensor fan size the repulsive field is calibrated for (one particle per 11.25°).
REFERENCE_RAYS = 32


def boundary_points(points_xy: np.ndarray, nearest: int, n: int, gap: float) -> np.ndarray:
    """Indices of up to ``n`` particles on the boundary around particle ``nearest``: those linked
    to it through chains of particles at most ``gap`` m apart, nearest first (step 2)."""
    rel = points_xy - points_xy[nearest]
    d0 = np.sqrt(np.add.reduce(rel * rel, axis=1))  # np.linalg.norm(rel, axis=1)
    order = np.argsort(d0, kind="stable")[: max(4 * n, n + 1)]
    pts = points_xy[order]
    pair = pts[:, None, :] - pts[None, :, :]
    link = np.sqrt(np.add.reduce(pair * pair, axis=2)) <= gap
    member = np.zeros(len(pts), dtype=bool)
    member[0] = True  # order[0] is the nearest particle itself (distance 0)
    frontier = member.copy()
    while frontier.any():
        reach = link[frontier].any(axis=0) & ~member
        member |= reach
        frontier = reach
    return order[member][:n]


def boundary_tangent(points_xy: np.ndarray, robot_xy: np.ndarray) -> np.ndarray:
    """Unit tangent (2,) at ``points_xy[0]`` of the least-squares cubic through ``points_xy``
    (k, 2), fitted in the frame whose ordinate points from ``points_xy[0]`` to the robot."""
    p0 = points_xy[0]
    v = robot_xy - p0
    nv = vector_length(v)
    v = v / nv if nv > 1e-9 else np.array([0.0, 1.0])
    u = np.array([v[1], -v[0]])
    rel = points_xy - p0
    a, b = rel @ u, rel @ v
    slope = 0.0
    spread = float(np.ptp(a)) if len(a) else 0.0
    if len(a) >= 2 and spread > 1e-6:
        deg = min(3, len(a) - 1)
        scale = spread
        vander = np.vander(a / scale, deg + 1, increasing=True)
        coef, *_ = np.linalg.lstsq(vander, b, rcond=None)
        slope = float(coef[1]) / scale  # d b / d a at a = 0
    t = u + slope * v
    return t / vector_length(t)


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
