"""Target reaching behavior (thesis §3.2.2.1, §3.2.3.1): attraction to the locked target."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from controllers.behaviors.base import QUIET, Behavior, BehaviorOutput, Stimulus
from controllers.fields import FieldParams, point_distances, vector_length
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


def attraction(position: np.ndarray, goal: np.ndarray, params: FieldParams) -> BehaviorOutput:
    """Eq. (1) attraction from ``position`` to ``goal`` (both (3,), m): direction
    (P_T − P_R)/|P_T − P_R| times |F|; triggered when the force is non-zero."""
    diff = np.asarray(goal, dtype=float) - position
    dist = vector_length(diff)
    mag = params.at(dist)
    if mag <= 0.0 or dist < 1e-9:
        return BehaviorOutput(info={"distance": dist})
    return BehaviorOutput(diff * (mag / dist), True, {"distance": dist})


class TargetReaching(Behavior):
    """Attractive target reaching force towards ``stimulus.target_goal`` (Table 1 parameters)."""

    name = "target_reaching"

    def __init__(self, params: FieldParams) -> None:
        self.params = params

    def respond(self, stimulus: Stimulus) -> BehaviorOutput:
        if stimulus.target_goal is None:
            return QUIET
        return attraction(stimulus.perception.position, stimulus.target_goal, self.params)
