"""What the planner tells the behaviors each tick (:class:`~mjswarm.types.PlannerOutput`):
the goal of a robot with a lock (solo, manager, worker), or none (free, candidate)."""

from __future__ import annotations

from controllers.planner.roles.robot import AuctionRobot, dist
from controllers.planner.roles.state import Phase, Role
from mjswarm.types import PlannerOutput

__all__ = ["idle_output", "planner_output"]

_OUTPUT_ROLE = {Role.MANAGER: "manager", Role.WORKER: "worker"}  # the others show as "free"


def planner_output(r: AuctionRobot) -> PlannerOutput:
    """This tick's output: the outbox, the lock's goal (a worker's by the communication
    behavior, §3.2.3.6, others' by target reaching), whether to hold (at the task or
    executing; a travelling worker never holds), the subtask engaged on and the fitness terms
    with the distance term F_d (m → fitness) and F_total."""
    s = r.auction
    lock = s.lock
    if lock is None or s.role in (Role.FREE, Role.CANDIDATE):
        return _free_output(r)
    fitness = dict(r.fitness.terms)
    fitness["distance"] = r.fitness.distance(dist(r.position, lock.position))
    fitness["total"] = fitness["net"] - fitness["distance"]
    executing = lock.engaged_at is not None and not lock.done
    hold = lock.arrived or executing
    if s.role == Role.WORKER:
        hold = hold and s.phase != Phase.TRAVEL
    return PlannerOutput(
        outbox=tuple(r.out),
        goal=lock.position.copy(),
        goal_kind="communication" if s.role == Role.WORKER else "target",
        hold=hold,
        engaged_task=lock.leaf if executing else None,
        role=_OUTPUT_ROLE.get(s.role, "free"),
        fitness=fitness,
    )


def _free_output(r: AuctionRobot) -> PlannerOutput:
    """No goal, role "free", what was sent this tick and the fitness terms."""
    if r.out:
        return PlannerOutput(outbox=tuple(r.out), role="free", fitness=r.fitness.terms)
    return idle_output(r)


def idle_output(r: AuctionRobot) -> PlannerOutput:
    """The output of a free robot that sends nothing: no goal, role "free", the fitness terms
    (the row's dict, shared: never changed). Most ticks the terms are those of the last such
    output (the same dict): the last one is then given again."""
    terms = r.fitness.terms
    idle = r.idle
    if idle is None or idle[0] is not terms:
        idle = r.idle = terms, PlannerOutput(role="free", fitness=terms)
    return idle[1]
