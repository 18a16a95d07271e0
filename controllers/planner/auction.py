"""Decentralised market-based task allocation (thesis §4.2.2), one ``TaskAllocator`` per robot.

Roles are taken freely (§4.2.2): a free robot that detects a task it can serve locks onto it
(target reaching, §3.2.3.1: the nearest). An uncorrelated task it executes alone (§4.1.1,
*solo*); for a task needing several robots it becomes the *manager* and runs the four phases
of §4.2.2.2-4.2.2.5 (request, response, acknowledge, execution). A free robot that answers a
request is a worker *candidate* until acknowledged; then it is a *worker*.

Each role is a small state machine in :mod:`controllers.planner.roles` (``free``,
``candidate``, ``solo``, ``manager``, ``worker``) over the robot's
:class:`~controllers.planner.roles.state.AuctionState` (role and phase as integer enums, one
deadline). This module is the thin allocator that steps them: each tick it dispatches the
inbox by packet type (:data:`HANDLERS`), steps the robot's role (:data:`ROLE_STEPS`) and says
where to go, for the swarm in one pass (:func:`step_all`: only the robots with something to
do are stepped, most robots most ticks being free with nothing heard, sensed or buffered) or
for one robot alone (:meth:`TaskAllocator.step`, a pass of one). Its fitness
(:class:`~controllers.planner.fitness.SwarmFitness`: the swarm's, one row per robot) is
updated before that, for the whole swarm in one pass (:func:`observe_all`) or for one robot
alone (:meth:`TaskAllocator.observe`).

A worker answers one TRP, so it is never committed to two managers; an unexpected acknowledge
is refused with an error report. Clocks are not synchronised: every robot has an offset and
converts a peer's times with the offset learnt from RequestTime/ResponseTime/AcknowledgeTime.
The allocator learns about other robots only from messages.

Failures it observes (fitness, §4.2.2.7): an allocated task it cannot lock onto or does not
reach before the acknowledge expires is a communication failure (§6.5.3.1, §6.5.3.3); chassis
contact is an obstacle avoidance failure (``SwarmFitness``). A target-lock fault reaches it
as device health in the perception (``Perception.target_lock_ok``): its lock onto a task
allocated to it fails, without touching the protocol.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from itertools import compress
from operator import attrgetter

import numpy as np

from controllers.planner.fitness import SwarmFitness
from controllers.planner.roles import candidate, free, manager, solo, worker
from controllers.planner.roles.lock import track
from controllers.planner.roles.output import idle_output, planner_output
from controllers.planner.roles.robot import AuctionRobot, draw_clock_offsets, swarm_fitness
from controllers.planner.roles.state import Phase, Role
from mjswarm.messages import (
    ExecuteCommandPacket,
    Message,
    ReleaseCommandPacket,
    TaskAcknowledgePacket,
    TaskInformPacket,
    TaskReportPacket,
    TaskRequestPacket,
    TaskResponsePacket,
)
from mjswarm.perceptions import Perceptions
from mjswarm.types import Perception, PlannerOutput, TargetDetection

__all__ = [
    "TaskAllocator",
    "Role",
    "Phase",
    "draw_clock_offsets",
    "observe_all",
    "step_all",
    "swarm_fitness",
]

_ROBOT_TOUCH = 1.2  # m: a bump with a detected robot this close is a robot contact


def observe_all(
    fitness: SwarmFitness,
    rows: np.ndarray,
    clock_offsets: np.ndarray,
    perceptions: Perceptions | Sequence[Perception],
    coverage: np.ndarray,
    at: np.ndarray | None = None,
) -> None:
    """One tick of the fitness of the robots ``rows`` (k,) of ``fitness``, in one pass over
    the columns of their perceptions, robots ``at`` (k,) of ``perceptions`` (a batch, or
    per-robot objects made one; None: every robot, in order): the tick's time on their own
    clocks (+ ``clock_offsets`` (k,) s), whether each obstacle sensor saw points, whether
    each chassis hit an obstacle (§4.2.2.7.3: the bump sensor fired and no robot the robot
    detector sees is within 1.2 m, which would be what it hit: bumping a robot is no
    obstacle crash), and their ``coverage`` (k,) fractions (0-1) of the fitness coverage
    window."""
    batch = Perceptions.of(perceptions)
    at = batch.rows(at)
    t = batch.time + clock_offsets
    offsets = batch.obstacle_offsets
    sensed = offsets[at + 1] > offsets[at]
    contact = batch.chassis_contact[at]
    bumped = contact.nonzero()[0]
    if len(bumped):
        contact[bumped] = ~batch.sees_robot_within(at[bumped], _ROBOT_TOUCH)
    fitness.update(rows, t, sensed, contact, coverage)


_ROLE = attrgetter("auction.role")
_BUFFER = attrgetter("auction.market.buffer")


def step_all(
    allocators: Sequence[TaskAllocator],
    perceptions: Perceptions | Sequence[Perception],
    inboxes: Sequence[Sequence[Message]],
    blocked: Sequence[bool],
    at: np.ndarray | None = None,
) -> list[PlannerOutput]:
    """One tick of k allocators, once their fitness is observed: their outputs, in order.
    Their perceptions are robots ``at`` (k,) of ``perceptions`` (a batch, or per-robot
    objects made one; None: every robot, in order). ``blocked`` (k): each robot's physical
    situation found it stuck or making no progress towards its goal (§3.2.2.9) on the last
    tick.

    Every robot reads its clock and takes its row of the batch (its perception object is
    built only where something reads it); only the robots with something to do
    (:func:`_busy`, from the targets each senses) are then stepped
    (:meth:`TaskAllocator._tick`). The others, free or candidates with nothing to do but
    wait, are left as they are and give their idle output
    (:func:`~controllers.planner.roles.output.idle_output`)."""
    batch = Perceptions.of(perceptions)
    robots = batch.rows(at).tolist()
    t = batch.time
    for r, i in zip(allocators, robots, strict=True):
        r.now, r.perceived = t + r.clock_offset, (batch, i)
    targets = batch.targets
    busy = _busy(allocators, inboxes, [targets[i] for i in robots])
    outputs = [None if b else idle_output(r) for r, b in zip(allocators, busy, strict=True)]
    for j in compress(range(len(busy)), busy):
        r = allocators[j]
        r._tick(inboxes[j], blocked[j])
        outputs[j] = planner_output(r)
    return outputs


def _busy(
    allocators: Sequence[TaskAllocator],
    inboxes: Sequence[Sequence[Message]],
    sensed: Sequence[tuple[TargetDetection, ...]],
) -> list[bool]:
    """Which of k allocators, their clock set for this tick, have anything to do (k): a
    first pass over the swarm keeps those with a message, a sensed target (``sensed``: the
    targets each senses this tick), a buffered request or a role other than free; of those,
    the free ones and candidates without a message only when due (:func:`_due`)."""
    roles = list(map(_ROLE, allocators))
    buffers = map(_BUFFER, allocators)
    busy = list(map(any, zip(roles, inboxes, sensed, buffers, strict=True)))
    for j in compress(range(len(busy)), busy):
        if not inboxes[j] and roles[j] in _WAITING:
            busy[j] = _due(allocators[j], bool(sensed[j]))
    return busy


_WAITING = frozenset({Role.FREE, Role.CANDIDATE})  # roles whose tick may be only a wait


def _due(r: TaskAllocator, sensing: bool) -> bool:
    """Whether a free robot or candidate with no message has anything to do this tick (at
    its clock ``now``): a candidate whose wait for the acknowledge ran out, a free robot
    that senses a target (``sensing``) or whose first buffered request is due for an
    answer. Otherwise its tick would change nothing that a later tick does not see the same: it would forget
    stale bookkeeping and drop expired requests (which grow only on ticks it is stepped,
    and change no decision)."""
    if r.auction.role == Role.CANDIDATE:
        return candidate.waited_out(r, r.now)
    return sensing or candidate.answer_due(r, r.now)


def _on_release(r: AuctionRobot, rel: ReleaseCommandPacket) -> None:
    """A release to this robot: its manager frees the worker, or a rival manager tells this
    one in its request phase that the task is taken."""
    if rel.worker_id == r.robot_id and not worker.on_release(r, rel):
        manager.on_taken(r, rel)


HANDLERS: dict[type, Callable[[AuctionRobot, object], None]] = {
    TaskRequestPacket: free.on_request,
    TaskResponsePacket: manager.on_response,
    TaskAcknowledgePacket: candidate.on_acknowledge,
    TaskInformPacket: manager.on_worker_status,
    TaskReportPacket: manager.on_worker_status,
    ExecuteCommandPacket: worker.on_execute,
    ReleaseCommandPacket: _on_release,
}
"""Packet type → the handler that reads it (each checks it is addressed to this robot and
that its role expects it)."""

ROLE_STEPS: dict[Role, Callable[[AuctionRobot], None]] = {
    Role.CANDIDATE: candidate.step,
    Role.SOLO: solo.step,
    Role.MANAGER: manager.step,
    Role.WORKER: worker.step,
}
"""Role → its tick, after the inbox. A robot free after it (or free all along) then looks
for a task or a request to answer (:func:`controllers.planner.roles.free.step`)."""

_LOCKED = frozenset({Role.SOLO, Role.MANAGER, Role.WORKER})  # roles that follow a lock


def _in_the_way(batch: Perceptions, i: int) -> bool:
    """Whether robot ``i``'s sensors find what could block its way this tick: obstacle points
    (the obstacle sensor), terrain too steep to climb (§3.2.3.7), another robot (the robot
    detector; robot separation against the goal's pull can hold a robot as an obstacle does)
    or a chassis contact (the bump sensor: a robot whose obstacle sensor failed finds the
    obstacle it is pressed against only so, and the crash is already its obstacle-avoidance
    failure, §6.5.3.2). A robot whose physical situation fires with none of them is slow by
    itself (a motor fault, §6.5.3.3), not blocked."""
    obstacles, robots = batch.obstacle_offsets, batch.robot_offsets
    return bool(
        obstacles[i + 1] > obstacles[i]
        or robots[i + 1] > robots[i]
        or len(batch.steep_points[i])
        or batch.chassis_contact[i]
    )


class TaskAllocator(AuctionRobot):
    """One robot's task planner: fitness bookkeeping plus the auction of §4.2.2.

    Constructed as :class:`~controllers.planner.roles.robot.AuctionRobot` (``robot_id``,
    ``primary_type``, ``config``, ``rng``, ``clock_offset`` s, ``communication_range`` m,
    ``fitness`` its row of the swarm's); ``stats`` and ``fitness`` are read by the
    simulator's observer. Each tick: :meth:`observe` (or :func:`observe_all` for the swarm),
    then :meth:`step` (or :func:`step_all`).
    """

    def observe(self, perception: Perception, coverage: float) -> None:
        """This robot's fitness tick alone (:func:`observe_all`, a pass of one): ``coverage``
        is the fraction of the region it covered within the fitness coverage window (Table
        12: 80 s)."""
        observe_all(
            self.fitness.swarm,
            np.array([self.fitness.robot]),
            np.array([self.clock_offset], dtype=float),
            (perception,),
            np.array([coverage], dtype=float),
        )

    def step(
        self, perception: Perception, inbox: Sequence[Message], blocked: bool = False
    ) -> PlannerOutput:
        """This robot's tick alone (:func:`step_all`, a pass of one), once this tick's fitness
        is observed. ``blocked``: the robot's physical situation found it stuck or making no
        progress towards its goal (§3.2.2.9) on the last tick."""
        return step_all((self,), (perception,), (inbox,), (blocked,))[0]

    def _tick(self, inbox: Sequence[Message], blocked: bool) -> None:
        """Process ``inbox`` and advance the protocol (the robot's role, then, if free, its
        search for a task or a request to answer), once :func:`step_all` has set this tick's
        clock and perception."""
        s = self.auction
        batch, i = self.perceived
        if blocked and s.role == Role.WORKER and s.phase == Phase.TRAVEL and _in_the_way(batch, i):
            s.commitment.blocked = True
        self.out = []
        targets = batch.targets[i]
        self.targets = {d.task_id: d for d in targets} if targets else {}
        for msg in inbox:
            packet = msg.packet()
            if packet is not None:
                HANDLERS[type(packet)](self, packet)
        role = s.role
        if role != Role.FREE:
            if role in _LOCKED:
                track(self)
            ROLE_STEPS[role](self)
        if s.role == Role.FREE:
            free.step(self)

    @property
    def role(self) -> Role:
        """The robot's role now."""
        return self.auction.role

    @property
    def manager_of(self) -> int | None:
        """The manager this robot answered (candidate) or works for (worker), else None."""
        trp = self.auction.commitment.trp
        if self.auction.role in (Role.CANDIDATE, Role.WORKER) and trp is not None:
            return trp.own_id
        return None

    @property
    def team(self) -> tuple[int, ...]:
        """The workers this robot has acknowledged while it is a manager."""
        if self.auction.role != Role.MANAGER:
            return ()
        return tuple(a.worker for a in self.auction.management.assigned)
