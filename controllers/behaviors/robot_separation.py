"""Robot separation behavior (thesis §3.2.2.3, §3.2.3.3): repulsion from every robot detected
within the robot separation detector range RSDSR.

The printed direction (P_Ri − P_R)/|…| points towards the other robot; the text says the force
is repulsive, "from the detected robot to the one that detected", which is what is used.
"""

from __future__ import annotations

from collections.abc import Hashable, Sequence

import numpy as np

from controllers.behaviors.base import QUIET, BehaviorOutput, PerceptionBehavior
from controllers.fields import (
    FieldParams,
    nearest_distances,
    point_distances,
    summed_force,
    summed_forces,
)
from mjswarm.types import Perception


class RobotSeparation(PerceptionBehavior):
    """Sum of eq. (1) repulsions from detected robots closer than ``rsdsr`` m."""

    name = "robot_separation"

    def __init__(self, params: FieldParams, rsdsr: float) -> None:
        self.params = params
        self.rsdsr = rsdsr

    @property
    def batch_key(self) -> Hashable:
        return (type(self), self.params, self.rsdsr)

    def respond_alone(self, p: Perception) -> BehaviorOutput:
        """One robot's repulsion; ``info`` gives the ``nearest`` distance (m) and the
        ``count`` of robots within RSDSR."""
        robots = p.robots
        if not robots:
            return QUIET
        diff = p.position - robots.positions  # away from each robot
        dist = point_distances(diff)
        dl = dist.tolist()
        if not all(d <= self.rsdsr for d in dl):  # the detector usually reaches just RSDSR
            near = dist <= self.rsdsr
            diff, dist = diff[near], dist[near]
            dl = dist.tolist()
            if not dl:
                return QUIET
        force, triggered = summed_force(diff, dist, self.params)
        return BehaviorOutput(force, triggered, {"nearest": min(dl), "count": float(len(dl))})

    def respond_vectorised(self, perceptions: Sequence[Perception]) -> list[BehaviorOutput]:
        """Every robot's repulsion (as :meth:`respond_alone`) in one pass over all their
        detections."""
        n = len(perceptions)
        counts = np.array([len(p.robots) for p in perceptions], dtype=np.intp)
        if not counts.any():
            return [QUIET] * n
        owner = np.repeat(np.arange(n), counts)
        seen = [p.robots.positions for p in perceptions if len(p.robots)]
        own = np.array([p.position for p in perceptions], dtype=float)
        diff = own[owner] - np.concatenate(seen)  # away from each detected robot
        dist = point_distances(diff)
        near = dist <= self.rsdsr  # the detector usually reaches just RSDSR
        if not near.all():
            owner, diff, dist = owner[near], diff[near], dist[near]
            counts = np.bincount(owner, minlength=n)
        forces, felt = summed_forces(owner, n, diff, dist, self.params)
        nearest = nearest_distances(dist, counts).tolist()
        return [
            BehaviorOutput(forces[i], f, {"nearest": d, "count": float(c)}) if c else QUIET
            for i, (c, f, d) in enumerate(zip(counts.tolist(), felt.tolist(), nearest, strict=True))
        ]
