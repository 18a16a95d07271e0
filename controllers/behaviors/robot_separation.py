"""Robot separation behavior (thesis §3.2.2.3, §3.2.3.3): repulsion from every robot detected
within the robot separation detector range RSDSR.

The printed direction (P_Ri − P_R)/|…| points towards the other robot; the text says the force
is repulsive, "from the detected robot to the one that detected", which is what is used.
"""

from __future__ import annotations

from controllers.behaviors.base import QUIET, Behavior, BehaviorOutput, Stimulus
from controllers.fields import FieldParams, point_distances, summed_force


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
        diff = stimulus.perception.position - robots.positions  # away from each robot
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
