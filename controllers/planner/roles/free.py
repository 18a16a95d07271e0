"""The free robot (§4.2.2): it hears every request, buffers those it could answer, and each
tick either locks onto the nearest sensed task it can serve (§3.2.3.1: alone, or as its
manager) or answers the best buffered request (:func:`candidate.respond`).

A TRP heard in another role may need something of that role first (:func:`on_request`): two
managers of one task, a candidate whose manager re-announced, a solo robot whose shared task
has a manager now.
"""

from __future__ import annotations

import math

from controllers.planner.roles import candidate, manager, solo
from controllers.planner.roles.lock import lock_onto
from controllers.planner.roles.robot import AuctionRobot
from controllers.planner.roles.state import Role
from mjswarm.messages import TaskRequestPacket
from mjswarm.types import TargetDetection, TaskKind

__all__ = ["on_request", "step", "choose_target"]

_BOOKKEEPING = 256  # remembered roots above which stale entries are forgotten


def on_request(r: AuctionRobot, trp: TaskRequestPacket) -> None:
    """A TRP from another robot: note the task has a manager, let a busy role react, and, if
    free and of the requested type, buffer it with its expiration on this robot's clock
    (the RequestTime gives the clock offset, §4.2.2.2)."""
    if trp.own_id == r.robot_id:
        return
    market = r.auction.market
    market.heard[trp.root_id] = r.now
    if r.auction.role != Role.FREE and _request_while_busy(r, trp):
        return
    if r.auction.role != Role.FREE or trp.requested_type != r.primary_type:
        return
    if market.unreachable.get(trp.root_id, -math.inf) > r.now:
        return  # it could not get there last time
    offset = trp.request_time - r.now  # §4.2.2.2 RequestTime sync
    market.sync[trp.own_id] = offset
    # the expiration on our clock, as r.local(own_id, expiration_time) gives it
    market.buffer.append((r.now, trp.expiration_time - offset, trp))


def _request_while_busy(r: AuctionRobot, trp: TaskRequestPacket) -> bool:
    """True when the TRP needs nothing more (this robot manages its task and keeps it)."""
    if manager.on_rival_request(r, trp):
        return True
    candidate.on_request(r, trp)
    solo.on_request(r, trp)
    return False


def step(r: AuctionRobot) -> None:
    """Forget stale bookkeeping, then lock onto a task (→ solo or manager) or answer a
    buffered request (→ candidate)."""
    market = r.auction.market
    if len(market.heard) + len(market.avoid) + len(market.unreachable) > _BOOKKEEPING:
        horizon = r.now - 2 * r.config.trp_expiration
        market.heard = {root: t for root, t in market.heard.items() if t > horizon}
        market.avoid = {root: t for root, t in market.avoid.items() if t > r.now}
        market.unreachable = {root: t for root, t in market.unreachable.items() if t > r.now}
    target = choose_target(r)
    if target is not None:
        market.buffer.clear()
        r.auction.lock = lock_onto(r, target)
        if target.kind == TaskKind.UNCORRELATED and target.kappa == 1:
            r.auction.role = Role.SOLO
        else:
            manager.start_managing(r, target)
        return
    candidate.respond(r)


def choose_target(r: AuctionRobot) -> TargetDetection | None:
    """The nearest sensed (sub)task this robot can serve (§3.2.3.1): of its type, not avoided,
    and, for a task needing several robots, only while it may allocate and no other manager
    is gathering robots for it."""
    market = r.auction.market
    best = None
    for d in r.targets.values():
        if d.sensor_type != r.primary_type or market.avoid.get(d.root_id, -math.inf) > r.now:
            continue
        alone = d.kind == TaskKind.UNCORRELATED and d.kappa == 1
        if not alone:
            if not r.can_allocate:
                continue
            if market.heard.get(d.root_id, -math.inf) > r.now - 2 * r.config.trp_expiration:
                continue  # another manager is already gathering robots for it
        if best is None or d.distance < best.distance:
            best = d
    return best
