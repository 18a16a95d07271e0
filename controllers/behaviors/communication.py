"""Communication behavior (thesis §3.2.2.6, §3.2.3.6): attraction to the one communication task
location the planner gave this robot (same law as target reaching, its own Table 1 set).

The printed direction (P_R − P_C)/|P_R − P_C| points away from the location; the behavior is
described as attractive, so the force points from the robot to the location.
"""

from __future__ import annotations

from controllers.behaviors.target_reaching import GoalBehavior
from controllers.fields import FieldParams


class Communication(GoalBehavior):
    """Attractive communication force towards ``stimulus.communication_goal``."""

    name = "communication"
    goal_of = "communication_goal"

    def __init__(self, params: FieldParams) -> None:
        self.params = params
