"""Communication behavior (thesis §3.2.2.6, §3.2.3.6): attraction to the one communication task
location the planner gave this robot (same law as target reaching, its own Table 1 set).

The printed direction (P_R − P_C)/|P_R − P_C| points away from the location; the behavior is
described as attractive, so the force points from the robot to the location.
"""

from __future__ import annotations

from controllers.behaviors.base import QUIET, Behavior, BehaviorOutput, Stimulus
from controllers.behaviors.target_reaching import attraction
from controllers.fields import FieldParams


class Communication(Behavior):
    """Attractive communication force towards ``stimulus.communication_goal``."""

    name = "communication"

    def __init__(self, params: FieldParams) -> None:
        self.params = params

    def respond(self, stimulus: Stimulus) -> BehaviorOutput:
        if stimulus.communication_goal is None:
            return QUIET
        return attraction(stimulus.perception.position, stimulus.communication_goal, self.params)
