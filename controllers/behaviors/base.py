"""A behavior of thesis Fig 12: what its input port carries and what its output port gives.

A behavior maps a :class:`Stimulus` (what its input port carries this tick) to a
:class:`BehaviorOutput` (its motor schema's force, unitless eq. (1) magnitude times a direction,
plus whether its perceptual schema fired). The unit's three control lines (§3.2.2) act around
it for the whole swarm at once: *suppress* blanks the input port and *reset* returns the
behavior to its initial state before it runs (:meth:`controllers.brain.Brain.respond`),
*inhibit* blocks the output port (:mod:`controllers.coordination`, which looks at every
behavior's output before deciding what to inhibit); the lines themselves come from the state
evaluation (:mod:`controllers.behaviors.state_evaluation`).
"""

from __future__ import annotations

from collections.abc import Hashable, Mapping, Sequence
from dataclasses import dataclass, field
from types import MappingProxyType

import numpy as np

from mjswarm.types import Perception

ZERO3 = np.zeros(3)
ZERO3.flags.writeable = False


@dataclass(frozen=True)
class Stimulus:
    """Input port contents for one tick.

    ``perception`` is the robot's sensing; ``target_goal`` (3,) m the target to reach (nearest
    detected target or the planner's target goal, §3.2.3.1); ``communication_goal`` (3,) m the
    communication task location (§3.2.3.6); ``mean_speed`` m/s the robot's average speed
    E{v_r} (adaptive wander's t_est, §3.2.3.5.2.3). ``precomputed`` holds, by behavior name,
    the answers of the :class:`PerceptionBehavior` behaviors already computed for this tick's perception
    together with every other robot's (:mod:`controllers.swarm`).
    """

    perception: Perception
    target_goal: np.ndarray | None = None
    communication_goal: np.ndarray | None = None
    mean_speed: float = 1.0
    precomputed: Mapping[str, BehaviorOutput] = field(default_factory=lambda: NOTHING_PRECOMPUTED)

    @property
    def time(self) -> float:
        """Simulation time in s."""
        return self.perception.time


@dataclass(frozen=True)
class BehaviorOutput:
    """A behavior's response: ``force`` (3,) and ``triggered`` (its perceptual schema fired and
    it produces a non-zero force). ``info`` carries numbers evaluators or logs use (e.g.
    ``distance`` m to the goal)."""

    force: np.ndarray = field(default_factory=lambda: ZERO3)
    triggered: bool = False
    info: dict[str, float] = field(default_factory=dict)


QUIET = BehaviorOutput()
NOTHING_PRECOMPUTED: Mapping[str, BehaviorOutput] = MappingProxyType({})


class Behavior:
    """Base class: subclasses set ``name`` and implement :meth:`respond` (and :meth:`reset`
    when they keep state)."""

    name: str = "behavior"

    def respond(self, stimulus: Stimulus) -> BehaviorOutput:
        """Motor response to the stimulus."""
        raise NotImplementedError

    def reset(self) -> None:
        """Return to the initial state (the reset line)."""


class PerceptionBehavior(Behavior):
    """A behavior without state whose response is a function of one tick's perception only,
    written for many robots at once.

    :meth:`respond_all` answers every robot's perception in one vectorised pass; one robot is
    a pass of one. A robot's answer does not depend on the other robots in the pass (its sums
    run over its own rows only). :meth:`respond` returns the answer already computed for the
    robot with the others (``Stimulus.precomputed``), or computes it as a pass of one. Two
    behaviors with equal :attr:`batch_key` give the same answers, so one may answer for both.
    """

    @property
    def batch_key(self) -> Hashable:
        """What the responses depend on besides the perception (its parameters)."""
        raise NotImplementedError

    def respond_all(self, perceptions: Sequence[Perception]) -> list[BehaviorOutput]:
        """The response to each of ``perceptions`` (one per robot), in order."""
        raise NotImplementedError

    def respond(self, stimulus: Stimulus) -> BehaviorOutput:
        out = stimulus.precomputed.get(self.name)
        return out if out is not None else self.respond_all([stimulus.perception])[0]
