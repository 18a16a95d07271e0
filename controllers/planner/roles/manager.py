"""The manager (§4.2.2.2-4.2.2.5): the robot that found a task needing several robots splits
it into subtasks and runs the four phases.

1. request (§4.2.2.2): one TRP (Table 3) per missing robot of each subtask, broadcast. At
   expiry with a subtask unanswered: lower RequestedFitness and re-announce, until the request
   timeout; then release the task and avoid it for a while ("go away"), or, for a correlated
   task, do its own subtask alone (§4.1.2).
2. response (§4.2.2.3): responses are kept per TRP if the responder is of the requested type,
   asks at least RequestedFitness and its F_success − F_failure ≥ 0 (§6.5.3).
3. acknowledge (§4.2.2.4): per TRP the highest-fitness response is acknowledged (Table 5).
4. execution (§4.2.2.5): execute commands when all are present (sync/sequential; each on
   arrival for correlated) and the subtask is ready; release on success, error or timeout.

Phases are :class:`~controllers.planner.roles.state.Phase` REQUEST (1-3) and EXECUTE (4).
"""

from __future__ import annotations

from controllers.planner.roles.lock import LOST_TIME
from controllers.planner.roles.robot import EPS, SILENCE_REPORTS, AuctionRobot, dist
from controllers.planner.roles.state import Assignment, Phase, Role, Slot
from mjswarm.messages import (
    ExecuteCommandPacket,
    ReleaseCommandPacket,
    ReleaseReason,
    ReportStatus,
    TaskAcknowledgePacket,
    TaskInformPacket,
    TaskReportPacket,
    TaskRequestPacket,
    TaskResponsePacket,
)
from mjswarm.types import TargetDetection, TaskKind

__all__ = [
    "discover",
    "start_managing",
    "step",
    "on_response",
    "on_worker_status",
    "on_rival_request",
    "on_taken",
]

_TOGETHER = (TaskKind.SYNC_CORRELATED, TaskKind.SEQ_CORRELATED)  # kinds executed all at once


def discover(r: AuctionRobot, own: TargetDetection) -> bool:
    """Add the sensed subtasks of ``own``'s task to those known and rebuild the robots
    wanted (one per missing robot of each subtask); True when that list changed."""
    m = r.auction.management
    new = [d for d in r.targets.values() if d.root_id == own.root_id and d.task_id not in m.known]
    if not new and m.known:
        return False
    m.known.update({d.task_id: d for d in new})
    wants = [d for d in m.known.values() for _ in range(d.kappa - (d.task_id == own.task_id))]
    changed = [d.task_id for d in wants] != [d.task_id for d in m.wants]
    m.wants = wants
    return changed


def start_managing(r: AuctionRobot, own: TargetDetection) -> None:
    """§4.2.2.2 step 1–2: split the task into subtasks and request robots for them. Far
    subtasks may be out of sensing range: new ones are added as they come into view. With
    nothing to share yet (other subtasks done or not in view) the robot goes solo."""
    discover(r, own)
    s, m = r.auction, r.auction.management
    if not m.wants:
        s.role = Role.SOLO
        return
    s.role, s.phase = Role.MANAGER, Phase.REQUEST
    m.wait_all = any(d.kind in _TOGETHER for d in m.known.values())
    m.request_start = r.now
    m.requested_fitness = r.config.request_fitness
    r.stats["managed"] += 1
    _announce(r)


def _announce(r: AuctionRobot) -> None:
    """Broadcast one TRP per robot wanted, all expiring ``trp_expiration`` s from now."""
    m = r.auction.management
    expires = r.now + r.config.trp_expiration
    m.slots = []
    for d in m.wants:
        trp = TaskRequestPacket(
            packet_id=r.next_id(),
            own_id=r.robot_id,
            own_type=r.primary_type,
            requested_type=d.sensor_type,
            requested_task_type=int(d.kind),
            source_id=d.task_id,
            root_id=d.root_id,
            request_time=r.now,
            expiration_time=expires,
            own_fitness=r.fitness.net,
            requested_fitness=m.requested_fitness,
            own_position=tuple(map(float, r.position)),
            communication_range=float(r.communication_range),
            task_position=tuple(map(float, d.position)),
        )
        m.slots.append(Slot(trp, expires))
        r.send(trp)


def step(r: AuctionRobot) -> None:
    """One tick of the manager: give up without a comm unit or when its own subtask vanished
    before arrival; in REQUEST ask for newly seen subtasks or acknowledge at expiry; in
    EXECUTE run the execution phase."""
    if not r.sensed("has_comm_unit"):
        r.go_free()
        return
    s, m = r.auction, r.auction.management
    lock = s.lock
    if not lock.arrived and not lock.done and r.now - lock.last_seen > LOST_TIME:
        _release_all(r, ReleaseReason.ERROR)  # our own subtask vanished before we got there
        r.go_free()
        return
    if s.phase == Phase.REQUEST:
        own = r.targets.get(lock.leaf)
        if own is not None and discover(r, own):  # more subtasks in view: ask for them too
            m.wait_all = m.wait_all or own.kind in _TOGETHER
            _announce(r)
            return
        if r.now >= m.slots[0].expires - EPS:
            _acknowledge(r)
        return
    _execute(r)


def _best(options: list[tuple[float, float, TaskResponsePacket]]) -> TaskResponsePacket:
    """The response with the highest fitness (ties: the highest draw)."""
    return max(options, key=lambda o: (o[0], o[1]))[2]


def _acknowledge(r: AuctionRobot) -> None:
    """§4.2.2.4: acknowledge the best response of every TRP, or re-announce / give up.

    A TRP nobody answered may take the best spare responder of another TRP of this task
    that asked for the same robot type (candidates tend to prefer the same TRP)."""
    s, m = r.auction, r.auction.management
    chosen: list[tuple[Slot, TaskResponsePacket]] = []
    used: set[int] = set()
    spare = []
    for slot in m.slots:
        options = [o for o in slot.responses if o[2].own_id not in used]
        if options:
            rsp = _best(options)
            used.add(rsp.own_id)
            chosen.append((slot, rsp))
        else:
            spare.append(slot)
    for slot in spare:
        options = [
            o
            for other in m.slots
            if other.packet.requested_type == slot.packet.requested_type
            for o in other.responses
            if o[2].own_id not in used and o[0] >= slot.packet.requested_fitness
        ]
        if options:
            rsp = _best(options)
            used.add(rsp.own_id)
            chosen.append((slot, rsp))
    if len(chosen) < len(m.slots):
        cfg = r.config
        if r.now - m.request_start + cfg.trp_expiration > cfg.request_timeout + EPS:
            if not m.wait_all:
                # §4.1.2: correlated subtasks are done asynchronously. Nobody answered, so
                # clear the requests (§4.2.2.4) and do our own subtask alone; the others
                # stay for whoever finds them.
                m.slots, s.phase, s.role = [], Phase.NONE, Role.SOLO
                return
            r.go_free(avoid_root=s.lock.root)  # §4.2.2.2 step 3: release and go away
            return
        m.requested_fitness -= cfg.fitness_decrement
        _announce(r)
        return
    expires = r.now + r.config.arrival_timeout
    for slot, rsp in chosen:
        r.send(
            TaskAcknowledgePacket(
                packet_id=r.next_id(),
                response_packet_id=rsp.packet_id,
                manager_id=r.robot_id,
                worker_id=rsp.own_id,
                acknowledge_time=r.now,
                expiration_time=expires,
                source_id=slot.packet.source_id,
                task_position=slot.packet.task_position,
            ),
            to=rsp.own_id,
        )
        m.assigned.append(Assignment(rsp.own_id, slot.packet.source_id, heard=r.now))
    m.slots, s.phase, s.deadline = [], Phase.EXECUTE, expires


def _execute(r: AuctionRobot) -> None:
    """§4.2.2.5: execute commands when all are present, release when done or failed."""
    s, m = r.auction, r.auction.management
    lock = s.lock
    everyone = lock.arrived and all(a.arrived for a in m.assigned)
    if not everyone and r.now > s.deadline:  # §4.2.2.5 step 1: someone is missing
        _release_all(r, ReleaseReason.TIMEOUT)
        r.go_free()
        return
    silence = SILENCE_REPORTS * r.config.report_period
    if any(not a.done and r.now - a.heard > silence for a in m.assigned):
        # a worker fell silent (lost, or it never got the acknowledge)
        _release_all(r, ReleaseReason.ERROR)
        r.go_free()
        return
    if m.first_execute is not None and r.now - m.first_execute > r.config.execution_timeout:
        _release_all(r, ReleaseReason.TIMEOUT)
        r.go_free(avoid_root=lock.root)
        return
    if (
        not lock.done
        and lock.engaged_at is None
        and lock.ready
        and (everyone or (lock.arrived and not m.wait_all))
    ):
        lock.engaged_at = r.now
        m.first_execute = m.first_execute or r.now
    for a in m.assigned:
        if not a.executed and a.ready and (everyone or (a.arrived and not m.wait_all)):
            r.send(
                ExecuteCommandPacket(
                    packet_id=r.next_id(),
                    manager_id=r.robot_id,
                    worker_id=a.worker,
                    source_id=a.leaf,
                    command_time=r.now,
                ),
                to=a.worker,
            )
            a.executed = True
            m.first_execute = m.first_execute or r.now
    if lock.done and all(a.done for a in m.assigned):
        _release_all(r, ReleaseReason.SUCCESS)
        r.go_free()


def _release_all(r: AuctionRobot, reason: ReleaseReason) -> None:
    """A release command to every worker not done yet."""
    for a in r.auction.management.assigned:
        if not a.done:
            r.send(
                ReleaseCommandPacket(
                    packet_id=r.next_id(),
                    manager_id=r.robot_id,
                    worker_id=a.worker,
                    root_id=r.auction.lock.root,
                    release_time=r.now,
                    reason=int(reason),
                ),
                to=a.worker,
            )


# -- messages --------------------------------------------------------------------------------


def on_response(r: AuctionRobot, rsp: TaskResponsePacket) -> None:
    """A TRSP to this manager in its request phase: keep it with its TRP if acceptable."""
    s = r.auction
    if rsp.manager_id != r.robot_id or s.role != Role.MANAGER or s.phase != Phase.REQUEST:
        return
    s.market.sync[rsp.own_id] = rsp.response_time - r.now  # Table 4 ResponseTime sync
    for slot in s.management.slots:
        if slot.packet.packet_id != rsp.packet_id or r.now > slot.expires:
            continue
        # §6.5.3: the responder's F_success − F_failure = OwnFitness + F_d must be ≥ 0
        net = rsp.own_fitness + r.fitness.distance(
            dist(rsp.own_position, slot.packet.task_position)
        )
        if (
            net >= 0.0
            and rsp.own_fitness >= slot.packet.requested_fitness
            and rsp.own_type == slot.packet.requested_type
        ):
            slot.responses.append((rsp.own_fitness, float(r.rng.random()), rsp))


def on_worker_status(r: AuctionRobot, pkt: TaskInformPacket | TaskReportPacket) -> None:
    """An arrival inform or a report from one of this manager's workers; an error report
    releases everyone (§4.2.2.5 step 3)."""
    s = r.auction
    if pkt.manager_id != r.robot_id or s.role != Role.MANAGER:
        return
    for a in s.management.assigned:
        if a.worker != pkt.worker_id or (a.leaf != pkt.source_id and pkt.source_id != -1):
            continue
        a.heard = r.now
        if isinstance(pkt, TaskInformPacket):
            a.arrived, a.ready = True, pkt.ready
            continue
        a.ready = pkt.ready
        if pkt.status == ReportStatus.WAITING:
            a.arrived = True
            a.executed = False  # still waiting: the execute command was lost, send it again
        elif pkt.status == ReportStatus.EXECUTING:
            a.arrived = True
        elif pkt.status == ReportStatus.DONE:
            a.arrived = a.done = True
        elif pkt.status == ReportStatus.ERROR:
            _release_all(r, ReleaseReason.ERROR)
            r.go_free()
            return


def on_rival_request(r: AuctionRobot, trp: TaskRequestPacket) -> bool:
    """Another robot's TRP for the task this robot manages. Two managers of one task: in the
    request phase the lower id keeps it (this one yields and may answer); past it, this one
    keeps it and answers with a TAKEN release. True when the TRP needs nothing more."""
    s = r.auction
    if not (s.role == Role.MANAGER and s.lock is not None and s.lock.root == trp.root_id):
        return False
    if s.phase == Phase.REQUEST and trp.own_id < r.robot_id:
        r.go_free()
        return False
    if s.phase != Phase.REQUEST:
        r.send(
            ReleaseCommandPacket(
                packet_id=r.next_id(),
                manager_id=r.robot_id,
                worker_id=trp.own_id,
                root_id=trp.root_id,
                release_time=r.now,
                reason=int(ReleaseReason.TAKEN),
            ),
            to=trp.own_id,
        )
    return True


def on_taken(r: AuctionRobot, rel: ReleaseCommandPacket) -> None:
    """A TAKEN release in the request phase: another manager holds this task; go away."""
    s = r.auction
    if (
        rel.reason == ReleaseReason.TAKEN
        and s.role == Role.MANAGER
        and s.phase == Phase.REQUEST
        and s.lock is not None
        and rel.root_id == s.lock.root
    ):
        r.go_free(avoid_root=rel.root_id)
