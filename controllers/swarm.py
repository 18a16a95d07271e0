"""Every robot's control tick, with the stateless behaviors vectorised over the swarm.

The simulator calls :meth:`Swarm.step` once per tick instead of each controller's ``step``.
Brains (:class:`controllers.brain.Brain`) keep their per-robot ``step``; what changes is that
the behaviors whose response is a function of the tick's perception alone
(:class:`~controllers.behaviors.base.PerceptionBehavior`: obstacle avoidance, robot
separation) answer for all robots in one vectorised pass (``respond_all``), and each brain
finds its robot's answer in ``Stimulus.precomputed``. A robot's answer does not depend on
which robots share the pass (each robot's sums run over its own rows only); a brain stepped
alone computes the same forces robot by robot, equal to rounding (``VECTORISE_FROM``).

From ``VECTORISE_FROM`` brains with the same drive on, their low-level controllers run as one
pass too: each brain coordinates its force (:meth:`Brain.coordinate`), the wheel commands of
all of them come from :func:`controllers.lowlevel.commands_from_forces`, and each brain
finishes its output (:meth:`Brain.finish`). Brains do not share state, so coordinating all of
them before finishing any changes nothing but the order of the work.

Brains whose behavior parameters differ are grouped by ``batch_key``; any other controller
is stepped as it is.
"""

from __future__ import annotations

import operator
from collections.abc import Sequence

import numpy as np

from controllers.behaviors.base import VECTORISE_FROM, BehaviorOutput, PerceptionBehavior
from controllers.brain import HALT, Brain
from controllers.lowlevel import commands_from_forces
from mjswarm.types import ControlOutput, DiffDriveParams, Perception, WheelCommand


class Swarm:
    """Steps a list of controllers together (see the module docstring). The grouping of the
    brains' perception behaviors is worked out once and again only when the list changes."""

    def __init__(self) -> None:
        self._controllers: tuple = ()
        self._groups: list[tuple[PerceptionBehavior, list[int]]] = []
        self._with_answers: list[bool] = []  # stepped alone, with the precomputed answers
        self._drives: list[tuple[DiffDriveParams, list[int]]] = []  # vectorised wheels

    def _plan(self, controllers: Sequence) -> None:
        groups: dict[tuple, tuple[PerceptionBehavior, list[int]]] = {}
        drives: dict[DiffDriveParams, list[int]] = {}
        for i, c in enumerate(controllers):
            if isinstance(c, Brain):
                for b in c.perception_behaviors():
                    groups.setdefault((b.name, b.batch_key), (b, []))[1].append(i)
                drives.setdefault(c.drive, []).append(i)
        self._groups = list(groups.values())
        self._with_answers = [isinstance(c, Brain) for c in controllers]
        self._drives = [(d, m) for d, m in drives.items() if len(m) >= VECTORISE_FROM]
        for _, members in self._drives:
            for i in members:
                self._with_answers[i] = False  # coordinated and finished by the drive group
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
        outputs: list = [None] * len(controllers)
        for drive, members in self._drives:
            ticks = [
                controllers[i].coordinate(perceptions[i], inboxes[i], precomputed[i])
                for i in members
            ]
            wheels = _wheels(drive, ticks, [perceptions[i] for i in members])
            for i, tick, w in zip(members, ticks, wheels, strict=True):
                outputs[i] = controllers[i].finish(tick, perceptions[i], w)
        for i, (c, p, inbox, pre, answers) in enumerate(
            zip(controllers, perceptions, inboxes, precomputed, self._with_answers, strict=True)
        ):
            if outputs[i] is None:
                outputs[i] = c.step(p, inbox, pre) if answers else c.step(p, inbox)
        return outputs


def _wheels(
    drive: DiffDriveParams, ticks: list, perceptions: list[Perception]
) -> list[WheelCommand]:
    """The wheel commands of coordinated brains: their forces through the low-level controller
    in one pass; a robot holding at its task stops."""
    moving = [i for i, t in enumerate(ticks) if not t.hold]
    wheels = [HALT] * len(ticks)
    if moving:
        forces = np.array([ticks[i].result.force for i in moving], dtype=float)
        normals = np.array([perceptions[i].terrain_normal for i in moving], dtype=float)
        headings = np.array([perceptions[i].heading for i in moving], dtype=float)
        velocities = np.array([perceptions[i].velocity for i in moving], dtype=float)
        left, right = commands_from_forces(forces, normals, headings, drive, velocities)
        for i, lw, rw in zip(moving, left.tolist(), right.tolist(), strict=True):
            wheels[i] = WheelCommand(lw, rw)
    return wheels
