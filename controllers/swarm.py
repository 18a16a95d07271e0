"""Every robot's control tick, with the stateless behaviors vectorised over the swarm.

The simulator calls :meth:`Swarm.step` once per tick instead of each controller's ``step``.
Brains (:class:`controllers.brain.Brain`) keep their per-robot ``step``; what changes is that
the behaviors whose response is a function of the tick's perception alone
(:class:`~controllers.behaviors.base.PerceptionBehavior`: obstacle avoidance, robot
separation) answer for all robots in one vectorised pass (``respond_all``), and each brain
finds its robot's answer in ``Stimulus.precomputed``. A robot's response does not depend on
which robots share the pass (each robot's sums run over its own rows only), so a brain
stepped alone computes the same forces.

Brains whose behavior parameters differ are grouped by ``batch_key``; any other controller
is stepped as it is.
"""

from __future__ import annotations

import operator
from collections.abc import Sequence

from controllers.behaviors.base import BehaviorOutput, PerceptionBehavior
from controllers.brain import Brain
from mjswarm.types import ControlOutput, Perception


class Swarm:
    """Steps a list of controllers together (see the module docstring). The grouping of the
    brains' perception behaviors is worked out once and again only when the list changes."""

    def __init__(self) -> None:
        self._controllers: tuple = ()
        self._groups: list[tuple[PerceptionBehavior, list[int]]] = []
        self._brains: list[bool] = []

    def _plan(self, controllers: Sequence) -> None:
        groups: dict[tuple, tuple[PerceptionBehavior, list[int]]] = {}
        for i, c in enumerate(controllers):
            if isinstance(c, Brain):
                for b in c.perception_behaviors():
                    groups.setdefault((b.name, b.batch_key), (b, []))[1].append(i)
        self._groups = list(groups.values())
        self._brains = [isinstance(c, Brain) for c in controllers]
        self._controllers = tuple(controllers)

    def step(
        self,
        controllers: Sequence,
        perceptions: Sequence[Perception],
        inboxes: Sequence[Sequence],
    ) -> list[ControlOutput]:
        """One control tick of every robot: ``controllers[i]`` gets ``perceptions[i]`` and
        ``inboxes[i]``; returns their outputs in order."""
        known = self._controllers
        if len(known) != len(controllers) or not all(map(operator.is_, known, controllers)):
            self._plan(controllers)
        precomputed: list[dict[str, BehaviorOutput]] = [{} for _ in controllers]
        for behavior, members in self._groups:
            name = behavior.name
            answers = behavior.respond_all([perceptions[i] for i in members])
            for i, out in zip(members, answers, strict=True):
                precomputed[i][name] = out
        return [
            c.step(p, inbox, pre) if brain else c.step(p, inbox)
            for c, p, inbox, pre, brain in zip(
                controllers, perceptions, inboxes, precomputed, self._brains, strict=True
            )
        ]
