"""Decentralised market-based task allocation (thesis §4.2.2), one ``TaskAllocator`` per robot.

Roles are taken freely (§4.2.2): a free robot that detects a task it can serve locks onto it
(target reaching, §3.2.3.1: the nearest). An uncorrelated task it executes alone (§4.1.1);
for a task needing several robots it becomes the *manager* and runs the four phases:

1. request (§4.2.2.2): one TRP (Table 3) per missing robot of each subtask, broadcast. At
   expiry with a subtask unanswered: lower RequestedFitness and re-announce, until the request
   timeout; then release the task and avoid it for a while ("go away").
2. response (§4.2.2.3): a free worker candidate buffers TRPs for a short time and answers only
   the one for which its fitness is highest (Table 4), one response at a time.
3. acknowledge (§4.2.2.4): per TRP the highest-fitness response is acknowledged (Table 5);
   responders whose F_success − F_failure < 0 are never acknowledged; if any TRP is
   unanswered, clear and go back to 1.
4. execution (§4.2.2.5): workers inform on arrival; the manager sends execute commands when
   all are present (sync/sequential; each on arrival for correlated) and the subtask is ready;
   workers report periodically; release on success, error or timeout.

A worker answers one TRP, so it is never committed to two managers; an unexpected acknowledge
is refused with an error report. Clocks are not synchronised: every robot has an offset and
converts a peer's times with the offset learnt from RequestTime/ResponseTime/AcknowledgeTime.
The allocator learns about other robots only from messages.

Failures it observes (fitness, §4.2.2.7): an allocated task it cannot lock onto or does not
reach before the acknowledge expires is a communication failure (§6.5.3.1, §6.5.3.3); chassis
contact is an obstacle avoidance failure (``FitnessTracker``). A target-lock fault reaches it
as device health in the perception (``Perception.target_lock_ok``): its lock onto a task
allocated to it fails, without touching the protocol.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from controllers.planner.fitness import PRESETS, FitnessTerms, FitnessTracker
from mjswarm.messages import (
    ExecuteCommandPacket,
    Message,
    Packet,
    ReleaseCommandPacket,
    ReleaseReason,
    ReportStatus,
    TaskAcknowledgePacket,
    TaskInformPacket,
    TaskReportPacket,
    TaskRequestPacket,
    TaskResponsePacket,
    make_message,
)
from mjswarm.scenario import AllocationConfig
from mjswarm.types import Perception, PlannerOutput, TargetDetection, TaskKind

__all__ = ["TaskAllocator", "draw_clock_offsets"]

_MISSING_TICKS = 2  # a task not sensed for this many ticks while at it is gone (done)
_DONE_TOLERANCE = 0.5  # s: executing at least Λ − this when the task vanished counts as reached
_LOST_TIME = 3.0  # s: a locked target not sensed for this long (before arrival) is given up
_SILENCE_REPORTS = 5  # a worker unheard for this many report periods is lost; an orphan gives up
_EPS = 1e-6  # s: clock comparisons tolerate float round-off of summed ticks
_ROBOT_TOUCH = 1.2  # m: a bump with a detected robot this close is a robot contact


def _obstacle_contact(p: Perception) -> bool:
    """An obstacle-avoidance failure (§4.2.2.7.3): the bump sensor fired and no robot the robot
    detector sees is close enough to be what it hit (bumping a robot is not an obstacle crash)."""
    return p.chassis_contact and not bool((p.robots.distances < _ROBOT_TOUCH).any())


def draw_clock_offsets(config: AllocationConfig, n: int, rng: np.random.Generator) -> np.ndarray:
    """Per-robot clock offsets (s), uniform in ±``clock_offset_spread``."""
    s = config.clock_offset_spread
    return rng.uniform(-s, s, n) if s > 0 else np.zeros(n)


def _dist(a: Sequence[float], b: Sequence[float]) -> float:
    return float(math.dist(tuple(a), tuple(b)))


@dataclass
class _Slot:
    """Manager side: one announced TRP and the responses it got."""

    packet: TaskRequestPacket
    expires: float  # local s
    responses: list[tuple[float, float, TaskResponsePacket]] = field(default_factory=list)


@dataclass
class _Assignment:
    """Manager side: one acknowledged worker."""

    worker: int
    leaf: int
    arrived: bool = False
    ready: bool = False
    executed: bool = False
    done: bool = False
    heard: float = 0.0  # local s of its last inform/report


@dataclass
class _Lock:
    """The (sub)task this robot itself is going to / at / executing."""

    leaf: int
    root: int
    position: np.ndarray
    execution_time: float
    ready: bool = True
    last_seen: float = 0.0
    missing: int = 0
    arrived: bool = False
    engaged_at: float | None = None
    done: bool = False


class TaskAllocator:
    """One robot's task planner: fitness bookkeeping plus the auction of §4.2.2.

    ``robot_id`` and ``primary_type`` identify the robot; ``clock_offset`` s is added to the
    simulation time to give its own clock; ``communication_range`` m is what its TRPs
    advertise.
    """

    def __init__(
        self,
        robot_id: int,
        primary_type: int,
        config: AllocationConfig,
        rng: np.random.Generator,
        clock_offset: float = 0.0,
        *,
        communication_range: float = math.inf,
    ) -> None:
        self.robot_id = robot_id
        self.primary_type = primary_type
        self.config = config
        self.rng = rng
        self.clock_offset = clock_offset
        self.communication_range = communication_range
        self.fitness = FitnessTracker(
            PRESETS[config.fitness], config.terms, config.avoidance_clear_time
        )
        self.state = "free"  # free | candidate | solo | manager | worker
        self.stats = {"managed": 0, "allocated": 0, "executed": 0, "responses": 0, "released": 0}
        self._counter = 0
        self._sync: dict[int, float] = {}  # peer -> (peer clock − own clock), s
        # root -> local time a TRP from another manager was heard
        self._heard: dict[int, float] = {}
        self._avoid: dict[int, float] = {}  # root -> local time until which it is avoided
        # root -> local time until which its TRPs are not answered (it could not get there)
        self._unreachable: dict[int, float] = {}
        self._buffer: list[tuple[float, float, TaskRequestPacket]] = []  # (received, expires, TRP)
        self._lock: _Lock | None = None
        # candidate / worker
        self._trp: TaskRequestPacket | None = None
        self._deadline = 0.0
        self._ack_deadline = 0.0
        self._ready_since: float | None = None
        self._blocked = False  # stuck or without progress on the way to the allocated subtask
        self._phase = ""
        self._last_report = -math.inf
        self._reported_ready = False
        # manager
        self._slots: list[_Slot] = []
        self._assigned: list[_Assignment] = []
        self._wants: list[TargetDetection] = []
        self._known: dict[int, TargetDetection] = {}  # the managed task's subtasks seen so far
        self._wait_all = True
        self._request_start = 0.0
        self._requested_fitness = 0.0
        self._first_execute: float | None = None
        self._out: list[Message] = []
        # the last "free" output that sent nothing, and the fitness terms it logs
        self._idle: tuple[FitnessTerms, PlannerOutput] | None = None

    # -- one tick -----------------------------------------------------------------------------

    def step(
        self,
        perception: Perception,
        inbox: Sequence[Message],
        coverage: float,
        blocked: bool = False,
    ) -> PlannerOutput:
        """Process ``inbox``, advance the protocol and say where to go. ``coverage`` is the
        fraction of the region covered within the fitness coverage window (Table 12: 80 s).
        ``blocked``: the robot's physical situation found it stuck or making no progress
        towards its goal (§3.2.2.9) on the last tick."""
        self.now = perception.time + self.clock_offset
        if blocked and self.state == "worker" and self._phase == "travel":
            self._blocked = True
        self.p = perception
        self._out = []
        self.fitness.observe(
            self.now, len(perception.obstacle_points) > 0, _obstacle_contact(perception)
        )
        self.terms = self.fitness.terms(self.now, coverage)
        self._targets = {d.task_id: d for d in perception.targets} if perception.targets else {}
        for msg in inbox:
            packet = msg.packet()
            if packet is not None:
                self._handle(packet)
        state = self.state
        if state != "free":
            if state != "candidate":
                self._track_lock()
            if state == "solo":
                self._solo_step()
            elif state == "manager":
                self._manager_step()
            elif state == "worker":
                self._worker_step()
            else:
                self._candidate_step()
        if self.state == "free":
            self._free_step()
        return self._output()

    @property
    def manager_of(self) -> int | None:
        """The manager this robot answered (candidate) or works for (worker), else None."""
        return (
            self._trp.own_id
            if self.state in ("candidate", "worker") and self._trp is not None
            else None
        )

    @property
    def team(self) -> tuple[int, ...]:
        """The workers this robot has acknowledged while it is a manager."""
        return tuple(a.worker for a in self._assigned) if self.state == "manager" else ()

    @property
    def can_allocate(self) -> bool:
        """May take part in task allocation: has a comm unit, F_success − F_failure ≥ 0 and has
        not tipped over (a physical fault, §6.5.3.3)."""
        return self.p.has_comm_unit and not self.p.tipped and self.terms.net >= 0.0

    def _send(self, packet: Packet, to: int | None = None) -> None:
        self._counter += 1
        self._out.append(make_message(packet, self.robot_id, self._counter, to))

    def _next_id(self) -> int:
        self._counter += 1
        return self.robot_id * 1_000_000 + self._counter

    def _local(self, peer: int, peer_time: float) -> float:
        """A peer's clock reading converted to this robot's clock."""
        return peer_time - self._sync.get(peer, 0.0)

    def _go_free(self, avoid_root: int | None = None) -> None:
        if avoid_root is not None:
            self._avoid[avoid_root] = self.now + self.config.avoid_time
        self.state, self._phase, self._lock, self._trp = "free", "", None, None
        self._slots, self._assigned, self._wants, self._first_execute = [], [], [], None
        self._known = {}

    # -- messages -----------------------------------------------------------------------------

    def _handle(self, pkt: Packet) -> None:
        me = self.robot_id
        if isinstance(pkt, TaskRequestPacket):
            if pkt.own_id != me:
                self._on_request(pkt)
        elif isinstance(pkt, TaskResponsePacket):
            if pkt.manager_id == me and self.state == "manager" and self._phase == "request":
                self._on_response(pkt)
        elif isinstance(pkt, TaskAcknowledgePacket):
            if pkt.worker_id == me:
                self._on_acknowledge(pkt)
        elif isinstance(pkt, (TaskInformPacket, TaskReportPacket)):
            if pkt.manager_id == me and self.state == "manager":
                self._on_worker_status(pkt)
        elif isinstance(pkt, ExecuteCommandPacket):
            if (
                pkt.worker_id == me
                and self.state == "worker"
                and self._trp is not None
                and pkt.manager_id == self._trp.own_id
                and self._lock is not None
                and pkt.source_id == self._lock.leaf
                and self._lock.engaged_at is None
            ):
                self._lock.engaged_at = self.now
                self._phase, self._deadline = "execute", self.now + self.config.execution_timeout
        elif isinstance(pkt, ReleaseCommandPacket) and pkt.worker_id == me:
            self._on_release(pkt)

    def _on_request(self, trp: TaskRequestPacket) -> None:
        self._heard[trp.root_id] = self.now
        if self.state != "free" and self._request_while_busy(trp):
            return
        if self.state != "free" or trp.requested_type != self.primary_type:
            return
        if self._unreachable.get(trp.root_id, -math.inf) > self.now:
            return  # it could not get there last time
        offset = trp.request_time - self.now  # §4.2.2.2 RequestTime sync
        self._sync[trp.own_id] = offset
        # the expiration on our clock, as _local(own_id, expiration_time) gives it
        self._buffer.append((self.now, trp.expiration_time - offset, trp))

    def _request_while_busy(self, trp: TaskRequestPacket) -> bool:
        """A TRP heard while not free: resolve two managers of one task, or give up a response
        or a solo task the TRP makes moot. True when the TRP needs nothing more."""
        mine = self.state == "manager" and self._lock is not None and self._lock.root == trp.root_id
        if mine:
            if self._phase == "request" and trp.own_id < self.robot_id:
                # two managers of one task: the lower id keeps it, this one may answer it
                self._go_free()
            else:
                if self._phase != "request":
                    self._send(
                        ReleaseCommandPacket(
                            self._next_id(),
                            self.robot_id,
                            trp.own_id,
                            trp.root_id,
                            self.now,
                            int(ReleaseReason.TAKEN),
                        ),
                        to=trp.own_id,
                    )
                return True
        if self.state == "candidate" and self._trp is not None and trp.own_id == self._trp.own_id:
            self._go_free()  # the manager re-announced: our response was not taken
        if self.state == "solo" and self._lock is not None and self._lock.root == trp.root_id:
            self._go_free()  # another robot manages the shared task we were heading for
        return False

    def _on_response(self, rsp: TaskResponsePacket) -> None:
        self._sync[rsp.own_id] = rsp.response_time - self.now  # Table 4 ResponseTime sync
        for slot in self._slots:
            if slot.packet.packet_id != rsp.packet_id or self.now > slot.expires:
                continue
            # §6.5.3: the responder's F_success − F_failure = OwnFitness + F_d must be ≥ 0
            net = rsp.own_fitness + self.fitness.distance(
                _dist(rsp.own_position, slot.packet.task_position)
            )
            if (
                net >= 0.0
                and rsp.own_fitness >= slot.packet.requested_fitness
                and rsp.own_type == slot.packet.requested_type
            ):
                slot.responses.append((rsp.own_fitness, float(self.rng.random()), rsp))

    def _on_acknowledge(self, tap: TaskAcknowledgePacket) -> None:
        expected = (
            self.state == "candidate"
            and self._trp is not None
            and tap.manager_id == self._trp.own_id
            and tap.response_packet_id == self._trp.packet_id
        )
        if not expected:  # never committed to two managers: refuse a stale or foreign acknowledge
            self._send(
                TaskReportPacket(
                    self._next_id(),
                    self.robot_id,
                    tap.manager_id,
                    -1,
                    self.now,
                    int(ReportStatus.ERROR),
                    False,
                ),
                to=tap.manager_id,
            )
            return
        trp = self._trp
        self._sync[tap.manager_id] = tap.acknowledge_time - self.now  # Table 5 AcknowledgeTime sync
        if not self.p.target_lock_ok:
            # §6.5.3.1: the robot cannot lock onto the task allocated to it (Table 19)
            self.fitness.communication_failure(self.now)
            self._report(ReportStatus.ERROR, False)
            self._go_free()
            return
        self.state, self._phase, self._ready_since = "worker", "travel", None
        self._blocked = False
        self._deadline = self._ack_deadline = self._local(tap.manager_id, tap.expiration_time)
        self._last_report = self.now
        self._lock = _Lock(
            tap.source_id, trp.root_id, np.array(tap.task_position), 0.0, last_seen=self.now
        )
        self.stats["allocated"] += 1

    def _on_worker_status(self, pkt: TaskInformPacket | TaskReportPacket) -> None:
        for a in self._assigned:
            if a.worker != pkt.worker_id or (a.leaf != pkt.source_id and pkt.source_id != -1):
                continue
            a.heard = self.now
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
            elif pkt.status == ReportStatus.ERROR:  # §4.2.2.5 step 3: an error releases everyone
                self._release_all(ReleaseReason.ERROR)
                self._go_free()
                return

    def _on_release(self, rel: ReleaseCommandPacket) -> None:
        if self.state == "worker" and self._trp is not None and rel.manager_id == self._trp.own_id:
            if rel.reason == ReleaseReason.TIMEOUT and self._phase == "travel":
                self._missed_arrival()
            self.stats["released"] += 1
            self._go_free()
        elif (
            rel.reason == ReleaseReason.TAKEN
            and self.state == "manager"
            and self._phase == "request"
            and self._lock is not None
            and rel.root_id == self._lock.root
        ):
            self._go_free(avoid_root=rel.root_id)

    # -- free: lock onto a task or answer a request -----------------------------------------------

    def _free_step(self) -> None:
        if (
            len(self._heard) + len(self._avoid) + len(self._unreachable) > 256
        ):  # forget stale bookkeeping
            horizon = self.now - 2 * self.config.trp_expiration
            self._heard = {r: t for r, t in self._heard.items() if t > horizon}
            self._avoid = {r: t for r, t in self._avoid.items() if t > self.now}
            self._unreachable = {r: t for r, t in self._unreachable.items() if t > self.now}
        target = self._choose_target()
        if target is not None:
            self._buffer.clear()
            self._lock = _Lock(
                target.task_id,
                target.root_id,
                np.array(target.position, float),
                target.execution_time,
                target.ready,
                self.now,
            )
            if target.kind == TaskKind.UNCORRELATED and target.kappa == 1:
                self.state = "solo"
            else:
                self._start_managing(target)
            return
        self._respond()

    def _choose_target(self) -> TargetDetection | None:
        """The nearest sensed (sub)task this robot can serve (§3.2.3.1)."""
        best = None
        for d in self._targets.values():
            if (
                d.sensor_type != self.primary_type
                or self._avoid.get(d.root_id, -math.inf) > self.now
            ):
                continue
            solo = d.kind == TaskKind.UNCORRELATED and d.kappa == 1
            if not solo:
                if not self.can_allocate:
                    continue
                if (
                    self._heard.get(d.root_id, -math.inf)
                    > self.now - 2 * self.config.trp_expiration
                ):
                    continue  # another manager is already gathering robots for it
            if best is None or d.distance < best.distance:
                best = d
        return best

    def _respond(self) -> None:
        """§4.2.2.3: answer the buffered TRP for which this robot's fitness is highest."""
        if not self._buffer:
            return
        self._buffer = [b for b in self._buffer if b[1] > self.now]
        if not self._buffer or self.now - self._buffer[0][0] < self.config.response_delay - _EPS:
            return
        candidates = self._buffer
        self._buffer = []
        if not self.can_allocate:
            return
        best, best_key = None, None
        # one tie-break draw per buffered TRP, in order: drawn together, the same numbers
        draws = self.rng.random(len(candidates)).tolist()
        net, position = self.terms.net, tuple(self.p.position)
        distance_fitness = self.fitness.distance
        for (_received, _expires, trp), draw in zip(candidates, draws, strict=True):
            fit = net - distance_fitness(_dist(position, trp.task_position))
            key = (fit, draw)
            if fit >= trp.requested_fitness and (best_key is None or key > best_key):
                best, best_key = trp, key
        if best is None:
            return
        self._send(
            TaskResponsePacket(
                best.packet_id,
                self.robot_id,
                best.own_id,
                self.primary_type,
                self.now,
                best_key[0],
                tuple(map(float, self.p.position)),
            ),
            to=best.own_id,
        )
        self.stats["responses"] += 1
        self.state, self._trp = "candidate", best
        self._deadline = self._local(best.own_id, best.expiration_time) + self.config.ack_wait

    def _candidate_step(self) -> None:
        if self.now > self._deadline:
            self._go_free()

    # -- the robot's own lock: sensing, arrival, completion ---------------------------------------

    def _track_lock(self) -> None:
        lock = self._lock
        det = self._targets.get(lock.leaf)
        if det is not None:
            lock.position = np.array(det.position, float)
            lock.execution_time, lock.ready, lock.last_seen, lock.missing = (
                det.execution_time,
                det.ready,
                self.now,
                0,
            )
            if det.distance <= self.config.arrive_distance:
                lock.arrived = True
            return
        lock.missing += 1
        if lock.done:
            return
        gone = (lock.arrived or lock.engaged_at is not None) and lock.missing >= _MISSING_TICKS
        if gone:  # the task vanished while we were at it: it is done
            lock.done = True
            if (
                lock.engaged_at is not None
                and self.now - lock.engaged_at >= lock.execution_time - _DONE_TOLERANCE
            ):
                self.fitness.target_reached(self.now)
                self.stats["executed"] += 1

    def _solo_step(self) -> None:
        lock = self._lock
        own = self._targets.get(lock.leaf)
        if (
            own is not None
            and own.kind != TaskKind.UNCORRELATED
            and not lock.done
            and self.can_allocate
        ):
            if self._discover(own):  # a subtask of a shared task came into view: manage it
                lock.engaged_at = None
                self._start_managing(own)
                return
        if lock.done or (not lock.arrived and self.now - lock.last_seen > _LOST_TIME):
            self._go_free()
        elif lock.engaged_at is None and lock.arrived and lock.ready:
            lock.engaged_at = self.now  # §4.1.1: execute in task time
        elif (
            lock.engaged_at is not None
            and self.now - lock.engaged_at > self.config.execution_timeout
        ):
            self._go_free(avoid_root=lock.root)

    # -- manager ----------------------------------------------------------------------------------

    def _discover(self, own: TargetDetection) -> bool:
        """Add the sensed subtasks of ``own``'s task to those known and rebuild the robots
        wanted (one per missing robot of each subtask); True when that list changed."""
        new = [
            d
            for d in self._targets.values()
            if d.root_id == own.root_id and d.task_id not in self._known
        ]
        if not new and self._known:
            return False
        self._known.update({d.task_id: d for d in new})
        wants = [
            d for d in self._known.values() for _ in range(d.kappa - (d.task_id == own.task_id))
        ]
        changed = [d.task_id for d in wants] != [d.task_id for d in self._wants]
        self._wants = wants
        return changed

    def _start_managing(self, own: TargetDetection) -> None:
        """§4.2.2.2 step 1–2: split the task into subtasks and request robots for them. Far
        subtasks may be out of sensing range: new ones are added as they come into view."""
        self._discover(own)
        if not self._wants:  # nothing to share yet (other subtasks done or not in view)
            self.state = "solo"
            return
        self.state, self._phase = "manager", "request"
        self._wait_all = any(
            d.kind in (TaskKind.SYNC_CORRELATED, TaskKind.SEQ_CORRELATED)
            for d in self._known.values()
        )
        self._request_start = self.now
        self._requested_fitness = self.config.request_fitness
        self.stats["managed"] += 1
        self._announce()

    def _announce(self) -> None:
        expires = self.now + self.config.trp_expiration
        self._slots = []
        for d in self._wants:
            trp = TaskRequestPacket(
                self._next_id(),
                self.robot_id,
                self.primary_type,
                d.sensor_type,
                int(d.kind),
                d.task_id,
                d.root_id,
                self.now,
                expires,
                self.terms.net,
                self._requested_fitness,
                tuple(map(float, self.p.position)),
                float(self.communication_range),
                tuple(map(float, d.position)),
            )
            self._slots.append(_Slot(trp, expires))
            self._send(trp)

    def _manager_step(self) -> None:
        if not self.p.has_comm_unit:
            self._go_free()
            return
        lock = self._lock
        if not lock.arrived and not lock.done and self.now - lock.last_seen > _LOST_TIME:
            self._release_all(ReleaseReason.ERROR)  # our own subtask vanished before we got there
            self._go_free()
            return
        if self._phase == "request":
            own = self._targets.get(lock.leaf)
            if own is not None and self._discover(own):  # more subtasks in view: ask for them too
                self._wait_all = self._wait_all or own.kind in (
                    TaskKind.SYNC_CORRELATED,
                    TaskKind.SEQ_CORRELATED,
                )
                self._announce()
                return
            if self.now >= self._slots[0].expires - _EPS:
                self._acknowledge()
            return
        self._execute()

    def _acknowledge(self) -> None:
        """§4.2.2.4: acknowledge the best response of every TRP, or re-announce / give up.

        A TRP nobody answered may take the best spare responder of another TRP of this task
        that asked for the same robot type (candidates tend to prefer the same TRP)."""
        chosen: list[tuple[_Slot, TaskResponsePacket]] = []
        used: set[int] = set()
        spare = []
        for slot in self._slots:
            options = [r for r in slot.responses if r[2].own_id not in used]
            if options:
                rsp = max(options, key=lambda r: (r[0], r[1]))[2]
                used.add(rsp.own_id)
                chosen.append((slot, rsp))
            else:
                spare.append(slot)
        for slot in spare:
            options = [
                r
                for other in self._slots
                if other.packet.requested_type == slot.packet.requested_type
                for r in other.responses
                if r[2].own_id not in used and r[0] >= slot.packet.requested_fitness
            ]
            if options:
                rsp = max(options, key=lambda r: (r[0], r[1]))[2]
                used.add(rsp.own_id)
                chosen.append((slot, rsp))
        if len(chosen) < len(self._slots):
            if (
                self.now - self._request_start + self.config.trp_expiration
                > self.config.request_timeout + _EPS
            ):
                if not self._wait_all:
                    # §4.1.2: correlated subtasks are done asynchronously. Nobody answered, so
                    # clear the requests (§4.2.2.4) and do our own subtask alone; the others
                    # stay for whoever finds them.
                    self._slots, self._phase, self.state = [], "", "solo"
                    return
                self._go_free(avoid_root=self._lock.root)  # §4.2.2.2 step 3: release and go away
                return
            self._requested_fitness -= self.config.fitness_decrement
            self._announce()
            return
        expires = self.now + self.config.arrival_timeout
        for slot, rsp in chosen:
            self._send(
                TaskAcknowledgePacket(
                    self._next_id(),
                    rsp.packet_id,
                    self.robot_id,
                    rsp.own_id,
                    self.now,
                    expires,
                    slot.packet.source_id,
                    slot.packet.task_position,
                ),
                to=rsp.own_id,
            )
            self._assigned.append(_Assignment(rsp.own_id, slot.packet.source_id, heard=self.now))
        self._slots, self._phase, self._deadline = [], "execute", expires

    def _execute(self) -> None:
        """§4.2.2.5: execute commands when all are present, release when done or failed."""
        lock = self._lock
        everyone = lock.arrived and all(a.arrived for a in self._assigned)
        if not everyone and self.now > self._deadline:  # §4.2.2.5 step 1: someone is missing
            self._release_all(ReleaseReason.TIMEOUT)
            self._go_free()
            return
        silence = _SILENCE_REPORTS * self.config.report_period
        if any(not a.done and self.now - a.heard > silence for a in self._assigned):
            # a worker fell silent (lost, or it never got the acknowledge)
            self._release_all(ReleaseReason.ERROR)
            self._go_free()
            return
        if (
            self._first_execute is not None
            and self.now - self._first_execute > self.config.execution_timeout
        ):
            self._release_all(ReleaseReason.TIMEOUT)
            self._go_free(avoid_root=lock.root)
            return
        if (
            not lock.done
            and lock.engaged_at is None
            and lock.ready
            and (everyone or (lock.arrived and not self._wait_all))
        ):
            lock.engaged_at = self.now
            self._first_execute = self._first_execute or self.now
        for a in self._assigned:
            if not a.executed and a.ready and (everyone or (a.arrived and not self._wait_all)):
                self._send(
                    ExecuteCommandPacket(
                        self._next_id(), self.robot_id, a.worker, a.leaf, self.now
                    ),
                    to=a.worker,
                )
                a.executed = True
                self._first_execute = self._first_execute or self.now
        if lock.done and all(a.done for a in self._assigned):
            self._release_all(ReleaseReason.SUCCESS)
            self._go_free()

    def _release_all(self, reason: ReleaseReason) -> None:
        for a in self._assigned:
            if not a.done:
                self._send(
                    ReleaseCommandPacket(
                        self._next_id(),
                        self.robot_id,
                        a.worker,
                        self._lock.root,
                        self.now,
                        int(reason),
                    ),
                    to=a.worker,
                )

    # -- worker -----------------------------------------------------------------------------------

    def _report(self, status: ReportStatus, ready: bool) -> None:
        trp = self._trp
        self._send(
            TaskReportPacket(
                self._next_id(),
                self.robot_id,
                trp.own_id,
                self._lock.leaf if self._lock is not None else trp.source_id,
                self.now,
                int(status),
                ready,
            ),
            to=trp.own_id,
        )
        self._last_report, self._reported_ready = self.now, ready

    def _missed_arrival(self) -> None:
        """The allocated subtask was not reached before the acknowledge expired. A robot that
        kept moving towards it, only too slowly, failed (§6.5.3.3: a communication failure); one
        whose way was blocked (stuck, or no progress for a while) was given an unreachable
        task: no failure, and it keeps away from that task for a while."""
        root = self._lock.root if self._lock is not None else None
        if self._blocked:
            if root is not None:
                self._unreachable[root] = self.now + self.config.avoid_time
            self._go_free(avoid_root=root)
            return
        self.fitness.communication_failure(self.now)
        self._go_free()

    def _worker_step(self) -> None:
        lock = self._lock
        if lock.done:
            self._report(ReportStatus.DONE, True)
            self._go_free()
            return
        if self._phase == "travel":
            near = _dist(self.p.position, lock.position) <= self.config.arrive_distance
            if lock.arrived:
                self._send(
                    TaskInformPacket(
                        self._next_id(),
                        self.robot_id,
                        self._trp.own_id,
                        lock.leaf,
                        self.now,
                        lock.ready,
                    ),
                    to=self._trp.own_id,
                )
                self._phase, self._last_report, self._reported_ready = "wait", self.now, lock.ready
                self._deadline = self.now + self.config.execution_timeout
            elif near and lock.missing >= _MISSING_TICKS:  # at the place, but the task is gone
                self._report(ReportStatus.DONE, True)
                self._go_free()
            elif self.now > self._deadline:  # §6.5.3.3: did not reach the allocated task in time
                self._report(ReportStatus.ERROR, False)
                self._missed_arrival()
            elif self.now - self._last_report >= self.config.report_period:
                self._report(ReportStatus.TRAVELING, lock.ready)
            return
        if not lock.ready:
            self._ready_since = None
        elif self._ready_since is None:
            self._ready_since = self.now
        # ready and waiting, yet no execute command well after everyone had to be there
        orphan = (
            self._phase == "wait"
            and self._ready_since is not None
            and self.now - max(self._ack_deadline, self._ready_since)
            > _SILENCE_REPORTS * self.config.report_period
        )
        if orphan or self.now > self._deadline:  # released without hearing it, or the task stalls
            self._report(ReportStatus.ERROR, lock.ready)
            self._go_free()
            return
        status = ReportStatus.EXECUTING if self._phase == "execute" else ReportStatus.WAITING
        if (
            self.now - self._last_report >= self.config.report_period
            or lock.ready != self._reported_ready
        ):
            self._report(status, lock.ready)

    # -- output -----------------------------------------------------------------------------------

    def _output(self) -> PlannerOutput:
        lock = self._lock
        if lock is None or self.state in ("free", "candidate"):
            return self._free_output()
        fitness = self.terms.as_dict()
        fitness["distance"] = self.fitness.distance(_dist(self.p.position, lock.position))
        fitness["total"] = fitness["net"] - fitness["distance"]
        executing = lock.engaged_at is not None and not lock.done
        hold = lock.arrived or executing
        if self.state == "worker":
            hold = hold and self._phase != "travel"
        return PlannerOutput(
            outbox=tuple(self._out),
            goal=lock.position.copy(),
            goal_kind="communication" if self.state == "worker" else "target",
            hold=hold,
            engaged_task=lock.leaf if executing else None,
            role={"manager": "manager", "worker": "worker"}.get(self.state, "free"),
            fitness=fitness,
        )

    def _free_output(self) -> PlannerOutput:
        """No goal, role "free". Most ticks nothing is sent and the fitness terms are those of
        the last tick (the same object): the last such output is then given again."""
        if self._out:
            return PlannerOutput(outbox=tuple(self._out), role="free", fitness=self.terms.as_dict())
        if self._idle is None or self._idle[0] is not self.terms:
            self._idle = self.terms, PlannerOutput(role="free", fitness=self.terms.as_dict())
        return self._idle[1]
