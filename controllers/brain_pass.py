"""The brains' planning and output, as passes over the swarm (steps 3 and 5 of
:mod:`controllers.brain`).

:func:`plan_all` plans k brains in one pass: their planners' outputs (the task allocators'
in one pass, :func:`controllers.planner.auction.step_all`, which steps only the robots
whose planner has anything to do this tick; any other planner on its own), their goals and
the goals' status, as arrays over the robots with a goal (:func:`goal_status`); each brain's
:class:`Planned`. :func:`finish_all` finishes k brains' outputs once their wheel commands are
known: their mean-speed records and their outputs as columns
(:class:`~mjswarm.types.SwarmOutputs`, each :class:`~mjswarm.types.ControlOutput` made where
it is read). The swarm
(:mod:`controllers.swarm`) runs them for all its brains, :meth:`controllers.brain.Brain.step`
for one (k = 1): a robot's plan and output do not depend on the others in the pass.

A brain here is anything with ``planner`` (None, a
:class:`~controllers.planner.auction.TaskAllocator` or another planner with ``step``),
``fields`` (its field parameters by behavior name) and its mean-speed record ``speed_sum``
(m/s, summed over ``speed_ticks`` ticks).
"""

from __future__ import annotations

from collections.abc import Sequence
from itertools import repeat
from operator import attrgetter
from typing import NamedTuple

import numpy as np

from controllers.behaviors.target_reaching import nearest_target
from controllers.coordination_pass import Lazy, Records
from controllers.fields import FieldParams, point_distances
from controllers.planner.auction import TaskAllocator, step_all
from mjswarm.perceptions import Perceptions
from mjswarm.types import (
    ControlOutput,
    Perception,
    PlannerOutput,
    SwarmOutputs,
    WheelCommand,
    control_output,
)

__all__ = ["NO_PLAN", "Planned", "finish_all", "goal_status", "plan_all"]


class Planned(NamedTuple):
    """One brain's tick up to the physical situation (:func:`plan_all`): the planner's
    output, the goals of target reaching and communication ((3,) m or None), whether the robot
    holds at its task, whether it is meant to stand still (``exempt``: holding or at a goal),
    the goal whose field pulls it now (``reaching``, for the progress watch) and its fitness
    coverage (0-1)."""

    planner_output: PlannerOutput
    target_goal: np.ndarray | None
    comm_goal: np.ndarray | None
    hold: bool
    exempt: bool
    reaching: np.ndarray | None
    coverage: float


def plan_all(
    brains: Sequence,
    perceptions: Perceptions | Sequence[Perception],
    inboxes: Sequence[Sequence],
    coverage: Sequence[float],
    blocked: Sequence[bool],
    at: np.ndarray | None = None,
) -> list[Planned]:
    """Steps 2-3 of :mod:`controllers.brain` for k brains in one pass, once this tick's map
    update and their planners' observations of ``coverage`` (k fitness coverages, 0-1) are
    done: their planners' outputs (``blocked`` (k): each robot's physical situation found it
    stuck on the last tick), their goals and the goals' status, each robot's
    :class:`Planned` in order. Their perceptions are robots ``at`` (k,) of ``perceptions``
    (a batch, or per-robot objects made one; None: every robot, in order)."""
    batch = Perceptions.of(perceptions)
    at = batch.rows(at)
    outputs = _planner_outputs(brains, batch, at, inboxes, blocked)
    k = len(brains)
    holds = [bool(out.hold) for out in outputs]
    exempt = holds.copy()
    target: list[np.ndarray | None] = [None] * k
    comm: list[np.ndarray | None] = [None] * k
    reaching: list[np.ndarray | None] = [None] * k
    goals = list(map(_goal, brains, outputs, repeat(batch), at.tolist()))
    aiming = [j for j, g in enumerate(goals) if g is not None]
    if aiming:
        kinds = [_GOAL_KINDS[outputs[j].goal_kind == "communication"] for j in aiming]
        points = [goals[j] for j in aiming]
        arrived, pulls = goal_status(
            batch.position[at[aiming]],
            np.array(points),
            [brains[j].fields[kind] for j, kind in zip(aiming, kinds, strict=True)],
        )
        for j, kind, goal, a, pull in zip(aiming, kinds, points, arrived, pulls, strict=True):
            (comm if kind == "communication" else target)[j] = goal
            exempt[j] = holds[j] or a
            if pull:
                reaching[j] = goal
    return list(map(Planned, outputs, target, comm, holds, exempt, reaching, coverage))


_GOAL_KINDS = ("target_reaching", "communication")  # the field of a goal of another kind, of one
NO_PLAN = PlannerOutput()  # the output of a brain without a planner


def _planner_outputs(
    brains: Sequence,
    perceptions: Perceptions,
    at: np.ndarray,
    inboxes: Sequence[Sequence],
    blocked: Sequence[bool],
) -> list[PlannerOutput]:
    """Every brain's planner output of the tick (their perceptions: robots ``at`` of
    ``perceptions``): the task allocators' in one pass
    (:func:`~controllers.planner.auction.step_all`), any other planner's on its own, none
    (:data:`NO_PLAN`) without a planner."""
    planners = [b.planner for b in brains]
    outputs = [NO_PLAN] * len(brains)
    allocators = [j for j, p in enumerate(planners) if isinstance(p, TaskAllocator)]
    if len(allocators) == len(brains):
        return step_all(planners, perceptions, inboxes, blocked, at)
    if allocators:
        stepped = step_all(
            [planners[j] for j in allocators],
            perceptions,
            [inboxes[j] for j in allocators],
            [blocked[j] for j in allocators],
            at[allocators],
        )
        for j, out in zip(allocators, stepped, strict=True):
            outputs[j] = out
    for j, p in enumerate(planners):
        if p is not None and not isinstance(p, TaskAllocator):
            outputs[j] = p.step(perceptions[at.item(j)], inboxes[j], blocked=blocked[j])
    return outputs


def _goal(brain, out: PlannerOutput, perceptions: Perceptions, i: int) -> np.ndarray | None:
    """The goal (3,) m of the robot of row ``i`` of ``perceptions``, or None: its planner's;
    without a planner the nearest detected target it can serve (§3.2.3.1)."""
    if brain.planner is None:
        t = nearest_target(
            perceptions.position[i], perceptions.targets[i], perceptions.primary_type.item(i)
        )
        return None if t is None else np.asarray(t.position, dtype=float)
    return None if out.goal is None else np.asarray(out.goal, dtype=float)


def goal_status(
    positions: np.ndarray, goals: np.ndarray, fields: Sequence[FieldParams]
) -> tuple[list[bool], list[bool]]:
    """For the physical situation of m robots at ``positions`` (m, 3) m with one goal each
    (``goals`` (m, 3) m, pursued under ``fields`` (m)): whether each is at its goal (within
    the field's constant-force region R1, x1 m) and whether the goal's field pulls it now
    (for the progress check), m each. The distances come in one pass; each field is read
    at its robot's distance in floats (:meth:`FieldParams.at`)."""
    distance = point_distances(goals - positions).tolist()
    at = [d < field.x1 for d, field in zip(distance, fields, strict=True)]
    pulls = [field.at(d) > 0.0 for d, field in zip(distance, fields, strict=True)]
    return at, pulls


def finish_all(
    brains: Sequence,
    planned: Sequence[Planned],
    forces: np.ndarray,
    records: Sequence[Records],
    rows: Sequence[int],
    stuck: Sequence[int],
    perceptions: Perceptions | Sequence[Perception],
    wheels: np.ndarray,
    at: np.ndarray | None = None,
) -> SwarmOutputs:
    """Step 5 of :mod:`controllers.brain` for k brains once the wheel commands (k, 2) rad/s
    for their coordinated ``forces`` (k, 3) are known: the mean-speed records of those free
    to move (their measured speeds, m/s, in one pass over the velocities of robots ``at``
    (k,) of ``perceptions``, a batch or per-robot objects made one; None: every robot, in
    order) and the brains' outputs as columns (:class:`~mjswarm.types.SwarmOutputs`). Brain
    ``j``'s :class:`ControlOutput`, made on its first read, takes its activity and behavior
    forces from row ``rows[j]`` of its pass's ``records[j]`` and its physical situation's
    ``stuck[j]`` code."""
    moving = [j for j, pl in enumerate(planned) if not pl.hold]
    if moving:
        batch = Perceptions.of(perceptions)
        speeds = point_distances(batch.velocity[batch.rows(at)[moving]])
        for j, v in zip(moving, speeds.tolist(), strict=True):
            b = brains[j]
            b.speed_sum += v
            b.speed_ticks += 1
    outs = [pl.planner_output for pl in planned]

    def make(j: int) -> ControlOutput:
        pl, out, rec, row = planned[j], outs[j], records[j], rows[j]
        return control_output(
            WheelCommand(*wheels[j].tolist()),
            out.outbox,
            forces[j],
            Lazy(rec.behavior_forces, row),
            Lazy(_activity, rec, row, stuck[j], pl.hold, pl.coverage),
            out.engaged_task,
            out.role,
            out.fitness,
        )

    return SwarmOutputs(wheels, list(map(_OUTBOX, outs)), list(map(_ENGAGED, outs)), make)


_OUTBOX, _ENGAGED = attrgetter("outbox"), attrgetter("engaged_task")


def _activity(
    records: Records, row: int, stuck: int, hold: bool, coverage: float
) -> dict[str, float]:
    """A brain's activity of a tick (a fresh dict): the coordination's (its ``row`` of
    ``records``), then its physical situation's ``stuck`` code, whether it holds (state
    evaluation) and its fitness ``coverage`` (0-1)."""
    activity = dict(records.activity(row))
    activity["physical_situation"] = float(stuck)
    activity["state_evaluation"] = float(hold)
    activity["fitness_coverage"] = coverage
    return activity
