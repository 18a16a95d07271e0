"""Environment monitor behavior (thesis §3.2.2.7, §3.2.3.7): repulsion from terrain points whose
slope exceeds the limit α_s_thr and from banned regions while their time window is open.

Slope points come from the sensors (``Perception.steep_points``). A banned region
(``WorldConfig.banned``: rectangle x0, y0, x1, y1 m, banned for start ≤ t < stop s) repels from
its point nearest the robot; inside a region the robot is pushed towards the nearest edge at
full strength (distance 0). As with robot separation, the printed direction (P_S − P_R) is
reversed so the force repels, as the text says.
"""

from __future__ import annotations

from collections.abc import Hashable, Sequence

import numpy as np

from controllers.behaviors.base import Answers, PerceptionBehavior
from controllers.fields import (
    FieldParams,
    force_magnitude,
    point_distances,
    row_starts,
    summed_forces,
)
from mjswarm.perceptions import Perceptions

_NO_RECTS = np.zeros((0, 4))
_NO_RECTS.flags.writeable = False


def banned_rects(regions: Sequence, time: float) -> np.ndarray:
    """(k, 4) rectangles (x0, y0, x1, y1) of the regions banned at ``time`` s."""
    rects = [r.rect for r in regions if r.start <= time < r.stop]
    return np.array(rects, dtype=float).reshape(-1, 4)


def banned_region_forces(
    positions: np.ndarray, rects: np.ndarray, params: FieldParams
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Each of k robots' repulsion (k, 3) from rectangles ``rects`` (R, 4) (R > 0) from their
    ``positions`` (k, 3) m, with each rectangle's distance (k, R) m and |F| there (k, R): a
    robot inside one is pushed out through its nearest edge at full strength (distance 0)."""
    xy = positions[:, None, :2]  # (k, 1, 2)
    lo, hi = rects[:, :2], rects[:, 2:]
    diff = xy - np.clip(xy, lo, hi)  # away from each region when outside (k, R, 2)
    dist = np.linalg.norm(diff, axis=2)
    inside = dist < 1e-9
    if np.any(inside):
        robot, rect = inside.nonzero()
        here = xy[robot, 0]
        edges = np.concatenate([here - lo[rect], hi[rect] - here], axis=1)  # l, b, r, t
        diff[robot, rect] = _OUTWARDS[np.argmin(edges, axis=1)]
    mag = force_magnitude(dist, params)
    unit = diff / np.maximum(np.linalg.norm(diff, axis=2, keepdims=True), 1e-12)
    forces = np.zeros((len(positions), 3))
    forces[:, :2] = (mag[:, :, None] * unit).sum(axis=1)
    return forces, dist, mag


_OUTWARDS = np.array([[-1.0, 0.0], [0.0, -1.0], [1.0, 0.0], [0.0, 1.0]])  # through each edge


class EnvironmentMonitor(PerceptionBehavior):
    """Repulsive environment monitor field from slope-over-limit points and banned regions."""

    name = "environment_monitor"

    def __init__(self, params: FieldParams, banned: Sequence = ()) -> None:
        self.params = params
        self.banned = tuple(banned)

    @property
    def batch_key(self) -> Hashable:
        return (type(self), self.params, self.banned)

    def respond_all(self, perceptions: Perceptions, at: np.ndarray | None = None) -> Answers:
        """Every robot's repulsion in one pass over all their steep points and the regions
        banned now; ``info`` gives the ``nearest`` point's distance (m) and the counts of
        ``slope_points`` and ``banned_regions`` (absent, and no force, where there are
        none)."""
        at = perceptions.rows(at)
        k = len(at)
        rects = banned_rects(self.banned, perceptions.time) if self.banned else _NO_RECTS
        steep = perceptions.steep_points
        counts = np.array([len(steep[i]) for i in at.tolist()], dtype=np.intp).reshape(k)
        answering = np.arange(k) if len(rects) else counts.nonzero()[0]
        if not len(answering):
            return Answers.quiet(k)
        m = len(answering)
        forces = np.zeros((m, 3))
        felt = np.zeros(m, dtype=bool)
        nearest = np.full(m, np.inf)
        seeing = counts[answering].nonzero()[0]
        if len(seeing):
            rows = at[answering[seeing]].tolist()
            n_points = counts[answering[seeing]]
            points = np.concatenate([steep[i] for i in rows]).reshape(-1, 3)
            diff = np.repeat(perceptions.position[rows], n_points, axis=0) - points
            dist = point_distances(diff)
            starts = row_starts(n_points.tolist())
            forces[seeing], felt[seeing], nearest[seeing] = summed_forces(
                starts, diff, dist, self.params
            )
        ban = np.zeros((m, 3))
        if len(rects):
            ban, dist, mag = banned_region_forces(
                perceptions.position[at[answering]], rects, self.params
            )
            nearest = np.minimum(nearest, dist.min(axis=1))
            felt |= (mag > 0).any(axis=1)
        info = {
            "nearest": nearest,
            "slope_points": counts[answering].astype(float),
            "banned_regions": np.full(m, float(len(rects))),
        }
        answers = Answers(forces + ban, felt, info)  # the slope's and the regions' forces
        return answers if m == k else answers.placed(answering, k)
