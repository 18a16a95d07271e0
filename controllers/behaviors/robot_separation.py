"""Robot separation behavior (thesis §3.2.2.3, §3.2.3.3): repulsion from every robot detected
within the robot separation detector range RSDSR.

The printed direction (P_Ri − P_R)/|…| points towards the other robot; the text says the force
is repulsive, "from the detected robot to the one that detected", which is what is used.
"""

from __future__ import annotations

import numpy as np

from controllers.behaviors.base import QUIET, Behavior, BehaviorOutput, Stimulus
from controllers.fields import FieldParams, field_force, force_magnitude


class RobotSeparation(Behavior):
    """Sum of eq. (1) repulsions from detected robots closer than ``rsdsr`` m."""

    name = "robot_separation"

    def __init__(self, params: FieldParams, rsdsr: float) -> None:
        self.params = params
        self.rsdsr = rsdsr

    def respond(self, stimulus: Stimulus) -> BehaviorOutput:
        robots = stimulus.perception.robots
        if not robots:
            return QUIET
        pts = np.array([r.position for r in robots], dtype=float)
        me = stimulus.perception.position
        pts = pts[np.linalg.norm(pts - me, axis=1) <= self.rsdsr]
        if len(pts) == 0:
            return QUIET
        force, dist = field_force(me, pts, self.params, attract=False)
        triggered = bool(np.any(force_magnitude(dist, self.params) > 0))
        return BehaviorOutput(
            force, triggered, {"nearest": float(dist.min()), "count": float(len(pts))}
        )
