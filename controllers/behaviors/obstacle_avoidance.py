"""Obstacle avoidance behavior (thesis §3.2.2.2, §3.2.3.2): repulsive plus tangential field.

Repulsive, per obstacle (§3.2.2.2: "total obstacle avoidance field is evaluated as a vector sum
of each obstacle avoidance field of detected objects"; §3.2.3.2: F = f_rep1 |F|rep1 +
f_rep2 |F|rep2 + f_tan |F|tan). The detected particles (``Perception.obstacle_points``, in the
order of the sensor fan's rays) are split into obstacles where two successive particles lie
farther apart than ``gap`` m or than the fan's ray spacing allows (:func:`obstacle_groups`).
Each obstacle pushes the robot along the normalised linear combination of its particles'
forces (P_R − P_O)/|P_R − P_O|·|F|(d), with eq. (1)'s magnitude at its nearest particle, all
robots in one compiled pass (:mod:`~controllers.behaviors.obstacle_repulsion`). So an
obstacle pushes as hard however many rays hit it, two obstacles either side of a passage
push as two, not as the dozens of rays that hit them (docs/thesis-notes.md, "Obstacle
repulsion is per obstacle").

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

from collections.abc import Hashable, Sequence

import numpy as np

from controllers.behaviors.base import Answers, PerceptionBehavior
from controllers.behaviors.boundary_chains import boundary_chains
from controllers.behaviors.boundary_fit import boundary_slope_tangents
from controllers.behaviors.obstacle_repulsion import obstacle_field, ray_spacing
from controllers.fields import (
    FieldParams,
    force_magnitude,
    point_distances,
    row_starts,
)
from mjswarm.perceptions import Perceptions


def padded(point_sets: Sequence[np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """``point_sets[r]`` (k_r, 2) m as one zero-padded (robots, max k_r, 2) array and its
    (robots, max k_r) mask of real rows."""
    counts = np.array([len(p) for p in point_sets], dtype=np.intp)
    valid = np.arange(int(counts.max())) < counts[:, None]
    pts = np.zeros(valid.shape + (2,))
    pts[valid] = np.concatenate(point_sets)
    return pts, valid


def boundary_points(
    point_sets: Sequence[np.ndarray], nearest: Sequence[int], n: int, gap: float
) -> list[np.ndarray]:
    """Indices of up to ``n`` particles on the boundary around each robot's nearest particle
    (step 2): robot ``r``'s particles ``point_sets[r]`` (k_r, 2) m linked to its particle
    ``nearest[r]`` through chains of particles at most ``gap`` m apart, nearest first
    (:func:`~controllers.behaviors.boundary_chains.boundary_chains`)."""
    counts = np.array([len(p) for p in point_sets], dtype=np.intp)
    starts = np.zeros(len(counts), dtype=np.intp)
    np.cumsum(counts[:-1], out=starts[1:])
    points = np.ascontiguousarray(np.concatenate(point_sets)[:, :2], dtype=float)
    index, found = boundary_chains(
        points, starts, counts, np.asarray(nearest, dtype=np.intp), n, float(gap)
    )
    return [row[:f] for row, f in zip(index, found.tolist(), strict=True)]


def boundary_tangents(point_sets: Sequence[np.ndarray], robots_xy: np.ndarray) -> np.ndarray:
    """Unit tangents (robots, 2) at each robot's nearest boundary point (steps 3-4): robot ``r``
    at ``robots_xy[r]`` (robots, 2) m with boundary points ``point_sets[r]`` (k_r, 2) m, nearest
    first (:func:`padded_tangents`)."""
    pts, valid = padded(point_sets)
    return padded_tangents(pts, valid, robots_xy)


def padded_tangents(pts: np.ndarray, valid: np.ndarray, robots_xy: np.ndarray) -> np.ndarray:
    """:func:`boundary_tangents` of padded boundary points (:func:`padded`: ``pts`` (robots,
    m, 2) m, ``valid`` (robots, m) bool, each robot's real rows first, nearest first).

    The least-squares cubic through them is fitted in the frame whose ordinate points from
    the nearest point to the robot (degree k − 1 when fewer than 4 points), on abscissae
    scaled by their spread, and its slope at the nearest point gives the tangent: one
    compiled pass over the robots
    (:func:`~controllers.behaviors.boundary_fit.boundary_slope_tangents`). A spread below
    1e-6 m leaves the slope 0.
    """
    counts = np.count_nonzero(valid, axis=1).astype(np.intp)
    return boundary_slope_tangents(
        np.ascontiguousarray(pts, dtype=float),
        counts,
        np.ascontiguousarray(robots_xy, dtype=float),
    )


def tangential_directions(tangents_xy: np.ndarray, headings: np.ndarray) -> np.ndarray:
    """Headings (robots, 3) projected onto the vertical surfaces containing ``tangents_xy``
    (robots, 2) (steps 5-6): their horizontal parts (d·t)·t (robots, 3), length |d·t| ≤ 1."""
    t = np.zeros((len(tangents_xy), 3))
    t[:, :2] = tangents_xy
    return np.add.reduce(headings * t, axis=1)[:, None] * t


def obstacle_groups(
    points_xy: np.ndarray, owner: np.ndarray, robots_xy: np.ndarray, gap: float, rays: int
) -> np.ndarray:
    """Obstacle index (P,) of every particle: robot ``owner[j]``'s particles ``points_xy``
    (P, 2) m (each robot's together, in the order of its fan's ``rays`` rays, a full
    circle) split into obstacles as
    :func:`~controllers.behaviors.obstacle_repulsion.obstacle_field` splits them;
    ``robots_xy`` (n, 2) m."""
    count = len(owner)
    if count == 0:
        return np.zeros(0, dtype=np.intp)
    owner = np.asarray(owner, dtype=np.intp)
    starts = np.flatnonzero(np.r_[True, owner[1:] != owner[:-1]])
    counts = np.diff(np.r_[starts, count])
    points_xy = np.ascontiguousarray(points_xy, dtype=float)
    zeros = np.zeros(count)
    group, *_ = obstacle_field(
        points_xy,
        starts,
        counts,
        np.ascontiguousarray(robots_xy[owner[starts]], dtype=float),
        np.zeros((count, 3)),
        zeros,
        zeros,
        float(gap),
        ray_spacing(rays),
    )
    return group


class ObstacleAvoidance(PerceptionBehavior):
    """Repulsive + tangential obstacle avoidance force (Table 1: two parameter sets).

    ``gap`` (m) both splits the particles into obstacles and chains the tangential fit's
    boundary points; ``n_points`` is the fit's N; ``rays`` is the number of rays in the
    robot's obstacle-sensor fan (``sensors.obstacle_rays``), which sets how far apart one
    surface's particles may lie.
    """

    name = "obstacle_avoidance"

    def __init__(
        self,
        repulsive: FieldParams,
        tangential: FieldParams,
        n_points: int = 7,
        gap: float = 1.0,
        rays: int = 32,
    ) -> None:
        self.repulsive = repulsive
        self.tangential = tangential
        self.n_points = n_points
        self.gap = gap
        self.rays = rays
        # load (or compile) the kernels now, not on the first tick that needs them
        empty, none = np.zeros(0, dtype=np.intp), np.zeros(0)
        z2 = np.zeros((0, 2))
        obstacle_field(z2, empty, empty, z2, np.zeros((0, 3)), none, none, 1.0, 1.0)
        boundary_chains(z2, empty, empty, empty, n_points, float(gap))
        boundary_slope_tangents(np.zeros((0, 1, 2)), empty, z2)

    @property
    def batch_key(self) -> Hashable:
        return (type(self), self.repulsive, self.tangential, self.n_points, self.gap, self.rays)

    def respond_all(self, perceptions: Perceptions, at: np.ndarray | None = None) -> Answers:
        """Every robot's response in one pass (columns): the repulsive fields of all robots'
        particles, then the tangential fit (steps 1-6) of every robot that feels the
        tangential field. ``info`` gives the ``nearest`` particle's distance (m), the number
        of ``particles`` and the length of the ``tangential`` force (absent: nothing seen)."""
        at = perceptions.rows(at)
        k = len(at)
        counts_a, points = perceptions.obstacles(at)
        seeing = counts_a.nonzero()[0]
        if not len(seeing):
            return Answers.quiet(k)
        counts_a = counts_a[seeing].astype(np.intp, copy=False)
        starts_a = np.array(row_starts(counts_a.tolist()), dtype=np.intp)
        own = perceptions.position[at[seeing]]
        owner = np.arange(len(seeing)).repeat(counts_a)
        diff = own[owner] - points  # away from each particle
        dist = point_distances(diff)
        points_xy = np.ascontiguousarray(points[:, :2], dtype=float)
        _, force, felt, nearest, first = obstacle_field(
            points_xy,
            starts_a,
            counts_a,
            np.ascontiguousarray(own[:, :2], dtype=float),
            np.ascontiguousarray(diff, dtype=float),
            dist,
            force_magnitude(dist, self.repulsive),
            float(self.gap),
            ray_spacing(self.rays),
        )
        mag_tan = force_magnitude(nearest, self.tangential)
        turning = mag_tan > 0.0
        tangential = np.zeros(len(seeing))
        if np.count_nonzero(turning):
            turn = turning.nonzero()[0]
            # each turning robot's first nearest particle (step 1), then its boundary (step 2)
            index, found = boundary_chains(
                points_xy, starts_a[turn], counts_a[turn], first[turn],
                self.n_points, float(self.gap),
            )  # fmt: skip
            chosen = np.arange(self.n_points) < found[:, None]
            fit = np.zeros(chosen.shape + (2,))
            fit[chosen] = points_xy[(starts_a[turn, None] + index)[chosen]]
            tangent = padded_tangents(fit, chosen, own[turn, :2])
            heading = perceptions.heading[at[seeing[turn]]]
            f_tan = mag_tan[turn, None] * tangential_directions(tangent, heading)
            force[turn] += f_tan
            tangential[turn] = point_distances(f_tan)
        info = {"nearest": nearest, "particles": counts_a.astype(float), "tangential": tangential}
        answers = Answers(force, felt | turning, info)
        return answers if len(seeing) == k else answers.placed(seeing, k)
