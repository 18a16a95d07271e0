"""The solo robot: it executes its (sub)task alone, in task time (§4.1.1: an uncorrelated
task; §4.1.2: a correlated subtask nobody came to share). A subtask of a shared task coming
into view makes it the manager of that task; another robot's TRP for its task frees it."""

from __future__ import annotations

from controllers.planner.roles import manager
from controllers.planner.roles.lock import LOST_TIME
from controllers.planner.roles.robot import AuctionRobot
from controllers.planner.roles.state import Role
from mjswarm.messages import TaskRequestPacket
from mjswarm.types import TaskKind

__all__ = ["step", "on_request"]


def step(r: AuctionRobot) -> None:
    """Manage a shared task newly in view, else execute on arrival; free when done, lost
    before arrival (:data:`LOST_TIME` s unseen) or over the execution timeout (then the task
    is avoided)."""
    lock = r.auction.lock
    own = r.targets.get(lock.leaf)
    if own is not None and own.kind != TaskKind.UNCORRELATED and not lock.done and r.can_allocate:
        if manager.discover(r, own):  # a subtask of a shared task came into view: manage it
            lock.engaged_at = None
            manager.start_managing(r, own)
            return
    if lock.done or (not lock.arrived and r.now - lock.last_seen > LOST_TIME):
        r.go_free()
    elif lock.engaged_at is None and lock.arrived and lock.ready:
        lock.engaged_at = r.now  # §4.1.1: execute in task time
    elif lock.engaged_at is not None and r.now - lock.engaged_at > r.config.execution_timeout:
        r.go_free(avoid_root=lock.root)


def on_request(r: AuctionRobot, trp: TaskRequestPacket) -> None:
    """Another robot manages the shared task this one was heading for: free."""
    lock = r.auction.lock
    if r.auction.role == Role.SOLO and lock is not None and lock.root == trp.root_id:
        r.go_free()
