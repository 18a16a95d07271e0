"""Robot separation behavior (thesis §3.2.2.3, §3.2.3.3): repulsion from every robot detected
within the robot separation detector range RSDSR.

The printed direction (P_Ri − P_R)/|…| points towards the other robot; the text says the force
is repulsive, "from the detected robot to the one that detected", which is what is used.
"""

from __future__ import annotations

from collections.abc import Hashable

import numpy as np

from controllers.behaviors.base import Answers, PerceptionBehavior
from controllers.fields import (
    FieldParams,
    point_distances,
    row_starts,
    summed_forces,
)
from mjswarm.perceptions import Perceptions


class RobotSeparation(PerceptionBehavior):
    """Sum of eq. (1) repulsions from detected robots closer than ``rsdsr`` m."""

    name = "robot_separation"

    def __init__(self, params: FieldParams, rsdsr: float) -> None:
        self.params = params
        self.rsdsr = rsdsr

    @property
    def batch_key(self) -> Hashable:
        return (type(self), self.params, self.rsdsr)

    def respond_all(self, perceptions: Perceptions, at: np.ndarray | None = None) -> Answers:
        """Every robot's repulsion in one pass over all their detections (columns); ``info``
        gives the ``nearest`` distance (m) and the ``count`` of robots within RSDSR (absent,
        and no force, where there are none)."""
        at = perceptions.rows(at)
        k = len(at)
        counts_a, seen = perceptions.detected(at)
        seeing_a = counts_a.nonzero()[0]
        if not len(seeing_a):
            return Answers.quiet(k)
        seeing = seeing_a.tolist()
        counts = counts_a[seeing_a].tolist()
        own = perceptions.position[at[seeing_a]]
        diff = np.repeat(own, counts, axis=0) - seen  # away from each detected robot
        dist = point_distances(diff)
        near = dist <= self.rsdsr  # the detector usually reaches just RSDSR
        if not near.all():
            within = np.add.reduceat(near, row_starts(counts))
            seeing = [i for i, c in zip(seeing, within.tolist(), strict=True) if c]
            counts = within[within > 0].tolist()
            if not seeing:
                return Answers.quiet(k)
            diff, dist = diff[near], dist[near]
        forces, felt, nearest = summed_forces(row_starts(counts), diff, dist, self.params)
        info = {"nearest": nearest, "count": np.array(counts, dtype=float)}
        answers = Answers(forces, felt, info)
        return answers if len(seeing) == k else answers.placed(np.array(seeing), k)
