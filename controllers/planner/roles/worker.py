"""The worker (§4.2.2.5): acknowledged by a manager, it travels to its subtask (Phase
TRAVEL), informs on arrival and waits (WAIT), executes on the execute command (EXECUTE),
reports every ``report_period`` s and whenever its subtask's readiness changes, and is freed
by the manager's release, by its subtask's completion, or by its own deadlines.

A subtask not reached before the acknowledge expires is a communication failure (§6.5.3.3)
for a robot that kept moving towards it, or that was slow by itself; one whose way was
blocked (stuck, or without progress, with obstacles, steep terrain or robots in sensor
range, or with its chassis against something) gives the task up without a failure and
keeps away from it for a while.
"""

from __future__ import annotations

from controllers.planner.roles.lock import MISSING_TICKS
from controllers.planner.roles.robot import SILENCE_REPORTS, AuctionRobot, dist
from controllers.planner.roles.state import Phase, Role
from mjswarm.messages import (
    ExecuteCommandPacket,
    ReleaseCommandPacket,
    ReleaseReason,
    ReportStatus,
    TaskInformPacket,
    TaskReportPacket,
)

__all__ = ["report", "step", "on_execute", "on_release"]


def report(
    r: AuctionRobot, status: ReportStatus, ready: bool, source_id: int | None = None
) -> None:
    """A report to the manager of the answered TRP about this robot's subtask: ``source_id``,
    else the locked leaf, else the subtask the TRP asked for."""
    s, c = r.auction, r.auction.commitment
    trp = c.trp
    if source_id is None:
        source_id = s.lock.leaf if s.lock is not None else trp.source_id
    r.send(
        TaskReportPacket(
            packet_id=r.next_id(),
            worker_id=r.robot_id,
            manager_id=trp.own_id,
            source_id=source_id,
            report_time=r.now,
            status=int(status),
            ready=ready,
        ),
        to=trp.own_id,
    )
    c.last_report, c.reported_ready = r.now, ready


def _missed_arrival(r: AuctionRobot) -> None:
    """The allocated subtask was not reached before the acknowledge expired: a failure for a
    robot that kept moving towards it or was slow by itself (§6.5.3.3: a communication
    failure), none for one whose way was blocked (stuck, or no progress for a while, with
    obstacles, steep terrain or robots in sensor range, or a chassis contact): it keeps away
    from that task."""
    root = r.auction.lock.root if r.auction.lock is not None else None
    if r.auction.commitment.blocked:
        if root is not None:
            r.auction.market.unreachable[root] = r.now + r.config.avoid_time
        r.go_free(avoid_root=root)
        return
    r.fitness.communication_failure(r.now)
    r.go_free()


def step(r: AuctionRobot) -> None:
    """One tick of the worker in its phase."""
    s, c, cfg = r.auction, r.auction.commitment, r.config
    lock = s.lock
    if lock.done:
        report(r, ReportStatus.DONE, True)
        r.go_free()
        return
    if s.phase == Phase.TRAVEL:
        near = dist(r.position, lock.position) <= cfg.arrive_distance
        if lock.arrived:
            r.send(
                TaskInformPacket(
                    packet_id=r.next_id(),
                    worker_id=r.robot_id,
                    manager_id=c.trp.own_id,
                    source_id=lock.leaf,
                    inform_time=r.now,
                    ready=lock.ready,
                ),
                to=c.trp.own_id,
            )
            s.phase, c.last_report, c.reported_ready = Phase.WAIT, r.now, lock.ready
            s.deadline = r.now + cfg.execution_timeout
        elif near and lock.missing >= MISSING_TICKS:  # at the place, but the task is gone
            report(r, ReportStatus.DONE, True)
            r.go_free()
        elif r.now > s.deadline:  # §6.5.3.3: did not reach the allocated task in time
            report(r, ReportStatus.ERROR, False)
            _missed_arrival(r)
        elif r.now - c.last_report >= cfg.report_period:
            report(r, ReportStatus.TRAVELING, lock.ready)
        return
    if not lock.ready:
        c.ready_since = None
    elif c.ready_since is None:
        c.ready_since = r.now
    # ready and waiting, yet no execute command well after everyone had to be there
    orphan = (
        s.phase == Phase.WAIT
        and c.ready_since is not None
        and r.now - max(c.ack_deadline, c.ready_since) > SILENCE_REPORTS * cfg.report_period
    )
    if orphan or r.now > s.deadline:  # released without hearing it, or the task stalls
        report(r, ReportStatus.ERROR, lock.ready)
        r.go_free()
        return
    status = ReportStatus.EXECUTING if s.phase == Phase.EXECUTE else ReportStatus.WAITING
    if r.now - c.last_report >= cfg.report_period or lock.ready != c.reported_ready:
        report(r, status, lock.ready)


def on_execute(r: AuctionRobot, pkt: ExecuteCommandPacket) -> None:
    """The execute command of this worker's manager for its subtask: engage now; it has
    ``execution_timeout`` s."""
    s = r.auction
    trp, lock = s.commitment.trp, s.lock
    if (
        pkt.worker_id == r.robot_id
        and s.role == Role.WORKER
        and trp is not None
        and pkt.manager_id == trp.own_id
        and lock is not None
        and pkt.source_id == lock.leaf
        and lock.engaged_at is None
    ):
        lock.engaged_at = r.now
        s.phase, s.deadline = Phase.EXECUTE, r.now + r.config.execution_timeout


def on_release(r: AuctionRobot, rel: ReleaseCommandPacket) -> bool:
    """A release from this worker's manager frees it (a TIMEOUT while travelling is a missed
    arrival). True when it was this worker's release."""
    s = r.auction
    trp = s.commitment.trp
    if not (s.role == Role.WORKER and trp is not None and rel.manager_id == trp.own_id):
        return False
    if rel.reason == ReleaseReason.TIMEOUT and s.phase == Phase.TRAVEL:
        _missed_arrival(r)
    r.stats["released"] += 1
    r.go_free()
    return True
