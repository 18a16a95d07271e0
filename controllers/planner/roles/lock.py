"""The robot's own lock (§3.2.3.1): following the (sub)task it goes to, noticing arrival, and
deciding the task is done when it vanishes while the robot is at it. Used in the solo,
manager and worker roles."""

from __future__ import annotations

import numpy as np

from controllers.planner.roles.robot import AuctionRobot
from controllers.planner.roles.state import Lock
from mjswarm.types import TargetDetection

__all__ = ["MISSING_TICKS", "LOST_TIME", "lock_onto", "track"]

MISSING_TICKS = 2  # a task not sensed for this many ticks while at it is gone (done)
DONE_TOLERANCE = 0.5  # s: executing at least Λ − this when the task vanished counts as reached
LOST_TIME = 3.0  # s: a locked target not sensed for this long (before arrival) is given up


def lock_onto(r: AuctionRobot, target: TargetDetection) -> Lock:
    """A lock on a sensed (sub)task, seen now."""
    return Lock(
        leaf=target.task_id,
        root=target.root_id,
        position=np.array(target.position, float),
        execution_time=target.execution_time,
        ready=target.ready,
        last_seen=r.now,
    )


def track(r: AuctionRobot) -> None:
    """Update the lock from this tick's sensing: position, Λ, readiness, arrival (within
    ``arrive_distance`` m), completion (a task missing for :data:`MISSING_TICKS` ticks while
    the robot is at it or executing it; a target reached if executed for Λ − 0.5 s)."""
    lock = r.auction.lock
    det = r.targets.get(lock.leaf)
    if det is not None:
        lock.position = np.array(det.position, float)
        lock.execution_time, lock.ready, lock.last_seen, lock.missing = (
            det.execution_time,
            det.ready,
            r.now,
            0,
        )
        if det.distance <= r.config.arrive_distance:
            lock.arrived = True
        return
    lock.missing += 1
    if lock.done:
        return
    gone = (lock.arrived or lock.engaged_at is not None) and lock.missing >= MISSING_TICKS
    if gone:  # the task vanished while we were at it: it is done
        lock.done = True
        if lock.engaged_at is not None and r.now - lock.engaged_at >= (
            lock.execution_time - DONE_TOLERANCE
        ):
            r.fitness.target_reached(r.now)
            r.stats["executed"] += 1
