"""Target reaching behavior (thesis §3.2.2.1, §3.2.3.1): attraction to the locked target."""

from __future__ import annotations

from collections.abc import Hashable, Sequence

import numpy as np

from controllers.behaviors.base import Answers, Behavior, BehaviorOutput, Stimulus
from controllers.fields import FieldParams, force_magnitude, point_distances
from mjswarm.perceptions import Perceptions
from mjswarm.types import TargetDetection


def nearest_target(
    position: np.ndarray, targets: Sequence[TargetDetection], primary_type: int | None = None
) -> TargetDetection | None:
    """The detected target minimising the distance to the robot (§3.2.3.1), among those served
    by ``primary_type`` (all when None) and ready to be worked on; None when there is none."""
    usable = [
        t for t in targets if t.ready and (primary_type is None or t.sensor_type == primary_type)
    ]
    if not usable:
        return None
    pts = np.array([t.position for t in usable], dtype=float)
    return usable[int(point_distances(pts - position).argmin())]


def attractions(positions: np.ndarray, goals: np.ndarray, params: FieldParams) -> Answers:
    """Eq. (1) attraction of k robots at ``positions`` (k, 3) m to their ``goals`` (k, 3) m:
    direction (P_T − P_R)/|P_T − P_R| times |F|, triggered where the force is non-zero;
    ``info["distance"]`` (m) to the goal."""
    diff = goals - positions
    dist = point_distances(diff)
    mag = force_magnitude(dist, params)
    on = (mag > 0.0) & (dist >= 1e-9)
    if on.all():
        return Answers(diff * (mag / dist)[:, None], on, {"distance": dist})
    scale = np.where(on, mag / np.where(on, dist, 1.0), 0.0)
    force = np.where(on[:, None], diff * scale[:, None], 0.0)
    return Answers(force, on, {"distance": dist})


class GoalBehavior(Behavior):
    """An attraction to the goal the stimulus names (:attr:`goal_of`), answered for many
    robots at once (:meth:`respond_goals`); one robot is a pass of one."""

    params: FieldParams
    goal_of = "target_goal"  # the Stimulus field holding the goal

    @property
    def batch_key(self) -> Hashable:
        """What the responses depend on besides the perception and goal (its parameters)."""
        return (type(self), self.params)

    def respond_goals(
        self,
        perceptions: Perceptions,
        goals: Sequence[np.ndarray | None],
        at: np.ndarray | None = None,
    ) -> Answers:
        """The responses of k robots, ``at`` (k,) of ``perceptions`` (None: every robot), to
        their ``goals`` (k: (3,) m, None: no goal, no answer), in order."""
        k = len(goals)
        have = [j for j, g in enumerate(goals) if g is not None]
        if not have:
            return Answers.quiet(k)
        where = perceptions.rows(at)[have]
        to = np.array([goals[j] for j in have], dtype=float).reshape(-1, 3)
        answers = attractions(perceptions.position[where], to, self.params)
        return answers if len(have) == k else answers.placed(np.array(have), k)

    def respond(self, stimulus: Stimulus) -> BehaviorOutput:
        goal = getattr(stimulus, self.goal_of)
        return self.respond_goals(Perceptions.of([stimulus.perception]), [goal])[0]


class TargetReaching(GoalBehavior):
    """Attractive target reaching force towards ``stimulus.target_goal`` (Table 1 parameters)."""

    name = "target_reaching"

    def __init__(self, params: FieldParams) -> None:
        self.params = params
