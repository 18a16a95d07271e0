"""Obstacle avoidance behavior (thesis §3.2.2.2, §3.2.3.2): repulsive plus tangential field.

Repulsive, per obstacle (§3.2.2.2: "total obstacle avoidance field is evaluated as a vector sum
of each obstacle avoidance field of detected objects"; §3.2.3.2: F = f_rep1 |F|rep1 +
f_rep2 |F|rep2 + f_tan |F|tan). The detected particles (``Perception.obstacle_points``, in the
order of the sensor fan's rays) are split into obstacles where two successive particles lie
farther apart than ``gap`` m or than the fan's ray spacing allows (:func:`obstacle_groups`). Each obstacle pushes the robot along the
normalised linear combination of its particles' forces (P_R − P_O)/|P_R − P_O|·|F|(d), with
eq. (1)'s magnitude at its nearest particle (:func:`obstacle_repulsion`). So an obstacle
pushes as hard however many rays hit it, two obstacles either side of a passage push as
two, not as the dozens of rays that hit them (docs/thesis-notes.md, "Obstacle repulsion is
per obstacle").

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
from collections.abc import Hashable, Sequence

import numpy as np

from controllers.behaviors.base import Answers, PerceptionBehavior
from controllers.behaviors.boundary_chains import boundary_chains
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
    the nearest point to the robot. The cubic (degree k − 1 when fewer than 4 points) is
    fitted on abscissae scaled by their spread; robots with the same number of points are
    solved together by the SVD pseudo-inverse (the least-squares solution
    ``np.linalg.lstsq`` gives, with its default cutoff for small singular values). A spread
    below 1e-6 m leaves the slope 0.
    """
    counts = np.count_nonzero(valid, axis=1)
    p0 = pts[:, 0]
    v = robots_xy - p0
    nv = np.sqrt(v[:, 0] * v[:, 0] + v[:, 1] * v[:, 1])
    far = nv > 1e-9
    v = np.where(far[:, None], v / np.where(far, nv, 1.0)[:, None], [0.0, 1.0])
    u = np.empty_like(v)
    u[:, 0], u[:, 1] = v[:, 1], -v[:, 0]
    rel = pts - p0[:, None]
    a = rel[..., 0] * u[:, :1] + rel[..., 1] * u[:, 1:]  # abscissa, across the robot line
    b = rel[..., 0] * v[:, :1] + rel[..., 1] * v[:, 1:]  # ordinate, towards the robot
    spread = np.where(valid, a, -math.inf).max(axis=1) - np.where(valid, a, math.inf).min(axis=1)
    slope = np.zeros(len(counts))
    fit = (counts >= 2) & (spread > 1e-6)
    for k in sorted(set(counts[fit].tolist())):
        sel = (fit & (counts == k)).nonzero()[0]
        scale = spread[sel]
        x = a[sel, :k] / scale[:, None]
        vander = np.empty(x.shape + (min(3, k - 1) + 1,))
        vander[..., 0] = 1.0
        vander[..., 1] = x
        if k > 2:
            vander[..., 2] = x2 = x * x
            if k > 3:
                vander[..., 3] = x2 * x
        coef = np.linalg.pinv(vander) @ b[sel, :k, None]
        slope[sel] = coef[:, 1, 0] / scale  # d b / d a at a = 0
    t = u + slope[:, None] * v
    return t / np.sqrt(t[:, 0] * t[:, 0] + t[:, 1] * t[:, 1])[:, None]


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
    (P, 2) m, in the order of its fan's ``rays`` rays (a full circle), split into obstacles
    wherever two successive particles lie farther apart than the larger of ``gap`` m and
    1.5 times the distance between neighbouring rays at the farther particle's range (so a
    surface met up to ~48° off its normal stays one obstacle whatever the fan's resolution;
    a ray that passes between two obstacles splits them). The last particle of a fan closes
    the circle with its first. ``robots_xy`` (n, 2) m. Indices count 0, 1, … over all robots'
    obstacles in particle order (an obstacle that wraps round the fan's start takes its
    first index).
    """
    count = len(owner)
    if count == 0:
        return np.zeros(0, dtype=np.intp)
    rel = points_xy - robots_xy[owner]
    rng = np.sqrt(np.add.reduce(rel * rel, axis=1))
    spacing = 3.0 * math.sin(math.pi / rays)  # 1.5 × the chord between rays, per m of range

    same = owner[1:] == owner[:-1]  # successive particles of one fan
    breaks = (~same).nonzero()[0]  # each fan's last particle but the last fan's
    first = np.empty(len(breaks) + 1, dtype=np.intp)
    first[0] = 0
    first[1:] = breaks + 1
    last = np.empty_like(first)
    last[:-1] = breaks
    last[-1] = count - 1
    after = np.arange(1, count + 1)  # each particle's successor round its fan's circle
    after[last] = first
    step = points_xy[after] - points_xy
    apart = np.sqrt(np.add.reduce(step * step, axis=1))
    linked = apart <= np.maximum(gap, spacing * np.maximum(rng, rng[after]))
    joined = np.empty(count, dtype=bool)
    joined[0] = False
    joined[1:] = linked[:-1] & same
    group = (~joined).cumsum() - 1
    wraps = (group[last] != group[first]) & linked[last]
    if np.count_nonzero(wraps):
        # a wrapping fan's last obstacle takes its first one's index (a fan's last obstacle
        # is no other fan's first, so one relabelling pass suffices)
        relabel = np.arange(int(group[-1]) + 1)
        relabel[group[last[wraps]]] = group[first[wraps]]
        group = relabel[group]
    return group


def obstacle_repulsion(
    owner: np.ndarray,
    n: int,
    group: np.ndarray,
    diff: np.ndarray,
    dist: np.ndarray,
    p: FieldParams,
) -> tuple[np.ndarray, np.ndarray]:
    """Repulsive force (n, 3) of every robot and whether it feels it (n,) bool, summed over
    the robot's obstacles (``group``, see :func:`obstacle_groups`): F = f_rep1 |F|rep1 +
    f_rep2 |F|rep2 + … (§3.2.3.2). An obstacle's direction f_rep is the normalised linear
    combination of its particles' forces, Σ |F|(d_i) ``diff_i / d_i`` (away from each
    particle, nearer particles weighing more); its magnitude |F|rep is eq. (1) at its
    nearest particle, so an obstacle pushes as hard however many rays hit it. ``diff``
    (P, 3) m from particle to robot, ``dist`` (P,) m its lengths.
    """
    groups = int(group.max()) + 1 if len(group) else 0
    mag = force_magnitude(dist, p)
    safe = dist > 1e-9
    weighted = diff * np.where(safe, mag / np.where(safe, dist, 1.0), 0.0)[:, None]
    # one bincount for the three components: bin 3g + k sums column k of obstacle g's
    # particles in particle order, as three bincounts of one column each would
    cells = (3 * group)[:, None] + _XYZ
    direction = np.bincount(cells.ravel(), weighted.ravel(), 3 * groups).reshape(groups, 3)
    strongest = np.zeros(groups)
    np.maximum.at(strongest, group, mag)  # |F| falls with distance: the nearest particle's
    length = np.sqrt(np.add.reduce(direction * direction, axis=1))
    pushes = length > 1e-12
    scale = np.where(pushes, strongest / np.where(pushes, length, 1.0), 0.0)
    per_obstacle = direction * scale[:, None]
    whose = np.zeros(groups, dtype=np.intp)
    whose[group] = owner
    cells = (3 * whose)[:, None] + _XYZ
    forces = np.bincount(cells.ravel(), per_obstacle.ravel(), 3 * n).reshape(n, 3)
    return forces, np.bincount(whose, strongest > 0.0, minlength=n) > 0.0


_XYZ = np.arange(3)  # the columns of a force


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
        # load (or compile) step 2's kernel now, not on the first tick that needs it
        empty = np.zeros(0, dtype=np.intp)
        boundary_chains(np.zeros((0, 2)), empty, empty, empty, n_points, float(gap))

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
        counts_a = counts_a[seeing]
        starts = row_starts(counts_a.tolist())
        starts_a = np.array(starts)
        own = perceptions.position[at[seeing]]
        owner = np.arange(len(seeing)).repeat(counts_a)
        diff = own[owner] - points  # away from each particle
        dist = point_distances(diff)
        points_xy = points[:, :2]
        group = obstacle_groups(points_xy, owner, own[:, :2], self.gap, self.rays)
        force, felt = obstacle_repulsion(owner, len(seeing), group, diff, dist, self.repulsive)
        nearest = np.minimum.reduceat(dist, starts)
        mag_tan = force_magnitude(nearest, self.tangential)
        turning = mag_tan > 0.0
        tangential = np.zeros(len(seeing))
        if np.count_nonzero(turning):
            turn = turning.nonzero()[0]
            # each turning robot's first nearest particle (step 1), then its boundary (step 2)
            local = np.arange(len(dist)) - starts_a[owner]
            first = np.where(dist == nearest[owner], local, len(dist))
            first = np.minimum.reduceat(first, starts)[turn]
            index, found = boundary_chains(
                np.ascontiguousarray(points_xy, dtype=float),
                starts_a[turn].astype(np.intp), counts_a[turn].astype(np.intp),
                first.astype(np.intp), self.n_points, float(self.gap),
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
