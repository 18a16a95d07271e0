"""The worker candidate (§4.2.2.3-4.2.2.4): a free robot answers the one buffered TRP for
which its fitness is highest, then waits for that manager's acknowledge. The acknowledge
makes it a worker; anything else (the wait runs out, the manager re-announces) frees it. An
acknowledge it did not expect is refused with an error report: a robot is never committed to
two managers."""

from __future__ import annotations

import math

import numpy as np

from controllers.planner.roles import worker
from controllers.planner.roles.robot import EPS, AuctionRobot
from controllers.planner.roles.state import Commitment, Lock, Phase, Role
from mjswarm.messages import (
    ReportStatus,
    TaskAcknowledgePacket,
    TaskReportPacket,
    TaskRequestPacket,
    TaskResponsePacket,
)

__all__ = ["answer_due", "respond", "step", "waited_out", "on_request", "on_acknowledge"]


def respond(r: AuctionRobot) -> None:
    """§4.2.2.3: after the response delay, answer the buffered TRP for which this robot's
    fitness F_success − F_failure − F_d is highest and at least the RequestedFitness (ties
    broken by one draw per buffered TRP, drawn together) and become its candidate."""
    market = r.auction.market
    if not market.buffer:
        return
    market.buffer = [b for b in market.buffer if b[1] > r.now]
    if not market.buffer or not answer_due(r, r.now):
        return
    candidates = market.buffer
    market.buffer = []
    if not r.can_allocate:
        return
    best, best_key = None, None
    draws = r.rng.random(len(candidates)).tolist()
    net, position = r.fitness.net, tuple(r.position)
    distance_fitness = r.fitness.distance
    for (_received, _expires, trp), draw in zip(candidates, draws, strict=True):
        # math.dist as robot.dist computes it, without its per-call type check: ~1 µs less
        # for each of the ~10 TRPs a responding robot has buffered (1,000 robots)
        fit = net - distance_fitness(math.dist(position, trp.task_position))
        key = (fit, draw)
        if fit >= trp.requested_fitness and (best_key is None or key > best_key):
            best, best_key = trp, key
    if best is None:
        return
    r.send(
        TaskResponsePacket(
            packet_id=best.packet_id,
            own_id=r.robot_id,
            manager_id=best.own_id,
            own_type=r.primary_type,
            response_time=r.now,
            own_fitness=best_key[0],
            own_position=tuple(map(float, r.position)),
        ),
        to=best.own_id,
    )
    r.stats["responses"] += 1
    r.auction.role = Role.CANDIDATE
    r.auction.commitment = Commitment(trp=best)
    r.auction.deadline = r.local(best.own_id, best.expiration_time) + r.config.ack_wait


def answer_due(r: AuctionRobot, now: float) -> bool:
    """At ``now`` (own clock, s) the first of the robot's buffered TRPs (it has one) has been
    held for the response delay: time to answer (:func:`respond`)."""
    return not now - r.auction.market.buffer[0][0] < r.config.response_delay - EPS


def waited_out(r: AuctionRobot, now: float) -> bool:
    """At ``now`` (own clock, s) the candidate's wait for the acknowledge has run out."""
    return now > r.auction.deadline


def step(r: AuctionRobot) -> None:
    """No acknowledge within the wait: free again."""
    if waited_out(r, r.now):
        r.go_free()


def on_request(r: AuctionRobot, trp: TaskRequestPacket) -> None:
    """The manager re-announced its TRPs: this response was not taken."""
    trp_answered = r.auction.commitment.trp
    if (
        r.auction.role == Role.CANDIDATE
        and trp_answered is not None
        and trp.own_id == trp_answered.own_id
    ):
        r.go_free()


def on_acknowledge(r: AuctionRobot, tap: TaskAcknowledgePacket) -> None:
    """§4.2.2.4: the expected acknowledge makes this candidate a worker on the subtask it names,
    unless it may no longer allocate (its net fitness fell below zero since it answered: it
    declines) or cannot lock onto it (a communication failure, §6.5.3.1); any other is refused
    with an error report."""
    if tap.worker_id != r.robot_id:
        return
    trp = r.auction.commitment.trp
    expected = (
        r.auction.role == Role.CANDIDATE
        and trp is not None
        and tap.manager_id == trp.own_id
        and tap.response_packet_id == trp.packet_id
    )
    if not expected:  # never committed to two managers: refuse a stale or foreign acknowledge
        r.send(
            TaskReportPacket(
                packet_id=r.next_id(),
                worker_id=r.robot_id,
                manager_id=tap.manager_id,
                source_id=-1,
                report_time=r.now,
                status=int(ReportStatus.ERROR),
                ready=False,
            ),
            to=tap.manager_id,
        )
        return
    # Table 5 AcknowledgeTime sync
    r.auction.market.sync[tap.manager_id] = tap.acknowledge_time - r.now
    if not r.can_allocate:
        # §6.5.3: F_success − F_failure fell below zero since it answered (a failure in
        # between), so it takes no part in allocation: it declines, with no new failure
        worker.report(r, ReportStatus.ERROR, False, tap.source_id)
        r.go_free()
        return
    if not r.sensed("target_lock_ok"):
        # §6.5.3.1: the robot cannot lock onto the task allocated to it
        r.fitness.communication_failure(r.now)
        # the subtask it was given (a spare one differs from the one its TRP asked for)
        worker.report(r, ReportStatus.ERROR, False, tap.source_id)
        r.go_free()
        return
    s, c = r.auction, r.auction.commitment
    s.role, s.phase = Role.WORKER, Phase.TRAVEL
    c.ready_since, c.blocked = None, False
    s.deadline = c.ack_deadline = r.local(tap.manager_id, tap.expiration_time)
    c.last_report = r.now
    s.lock = Lock(
        leaf=tap.source_id,
        root=trp.root_id,
        position=np.array(tap.task_position),
        execution_time=0.0,
        last_seen=r.now,
    )
    r.stats["allocated"] += 1
