"""One robot's auction state (§4.2.2): its role and phase as integer enums, its deadline, the
(sub)task it is locked onto, and what each role remembers.

A robot is in one :class:`Role` at a time. The thesis's roles are the manager (it found a
task needing several robots and auctions its subtasks), the worker candidate (it answered a
request and waits for the acknowledge) and the worker (acknowledged, it goes to its subtask
and executes it on command). *Free* is the robot waiting for a task or a request; *solo* is a
robot doing a task alone (an uncorrelated task, §4.1.1, or a correlated subtask nobody came
for, §4.1.2). The :class:`Phase` says where a manager or worker is in its role.

Times are on the robot's own clock (s); positions in m. Nothing here sends or decides: the
role modules (``free``, ``candidate``, ``solo``, ``manager``, ``worker``) change this state
through small functions; :func:`released` is the one way back to free.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import IntEnum

import numpy as np

from mjswarm.messages import TaskRequestPacket, TaskResponsePacket
from mjswarm.types import TargetDetection

__all__ = [
    "Role",
    "Phase",
    "Lock",
    "Slot",
    "Assignment",
    "Market",
    "Commitment",
    "Management",
    "AuctionState",
    "released",
]


class Role(IntEnum):
    """What a robot is in the auction (§4.2.2; roles are taken freely)."""

    FREE = 0  # no task: may lock onto a sensed task or answer a request
    CANDIDATE = 1  # worker candidate: answered one TRP, waits for its acknowledge (§4.2.2.3)
    SOLO = 2  # executes its (sub)task alone (§4.1.1, §4.1.2)
    MANAGER = 3  # auctions the subtasks of the task it found (§4.2.2.2-4.2.2.5)
    WORKER = 4  # acknowledged: goes to its subtask and executes it on command (§4.2.2.5)


class Phase(IntEnum):
    """Where a manager or worker is in its role; NONE for the other roles. Numbered in the
    order they are passed: while a robot holds one lock, its phase only grows."""

    NONE = 0
    REQUEST = 1  # manager: TRPs out, collecting responses (§4.2.2.2-4.2.2.3)
    TRAVEL = 2  # worker: on its way to the subtask
    WAIT = 3  # worker: at the subtask, waiting for the execute command
    EXECUTE = 4  # manager: workers acknowledged (§4.2.2.5); worker: execute command received


@dataclass
class Lock:
    """The (sub)task this robot itself is going to / at / executing. ``leaf`` is the subtask's
    id, ``root`` its task's; ``position`` m; ``execution_time`` Λ s; ``last_seen`` and
    ``engaged_at`` local s; ``missing`` ticks not sensed."""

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


@dataclass
class Slot:
    """Manager side: one announced TRP, when it expires (local s) and the responses it got as
    (fitness, tie-break draw, response)."""

    packet: TaskRequestPacket
    expires: float
    responses: list[tuple[float, float, TaskResponsePacket]] = field(default_factory=list)


@dataclass
class Assignment:
    """Manager side: one acknowledged worker, the subtask ``leaf`` it was given, what its
    informs and reports said, and ``heard`` (local s) the last of them."""

    worker: int
    leaf: int
    arrived: bool = False
    ready: bool = False
    executed: bool = False
    done: bool = False
    heard: float = 0.0


@dataclass
class Market:
    """What a robot remembers of the others whatever its role (times local s): ``sync`` peer →
    (peer clock − own clock); ``heard`` root → when a TRP of another manager was heard;
    ``avoid`` root → until when the task is avoided ("go away"); ``unreachable`` root → until
    when its TRPs are not answered (it could not get there); ``buffer`` the TRPs a free robot
    holds for the response delay, as (received, expires, TRP)."""

    sync: dict[int, float] = field(default_factory=dict)
    heard: dict[int, float] = field(default_factory=dict)
    avoid: dict[int, float] = field(default_factory=dict)
    unreachable: dict[int, float] = field(default_factory=dict)
    buffer: list[tuple[float, float, TaskRequestPacket]] = field(default_factory=list)


@dataclass
class Commitment:
    """Candidate and worker side: the TRP answered (its sender is the manager), the
    acknowledge's arrival deadline ``ack_deadline``, ``ready_since`` (when the subtask was
    last seen becoming ready), ``blocked`` (stuck or without progress on the way while
    obstacles, steep terrain or robots were in sensor range, or the chassis touched something),
    ``last_report`` and what it said of readiness (times local s)."""

    trp: TaskRequestPacket | None = None
    ack_deadline: float = 0.0
    ready_since: float | None = None
    blocked: bool = False
    last_report: float = -np.inf
    reported_ready: bool = False


@dataclass
class Management:
    """Manager side: the TRPs out (``slots``), the workers acknowledged (``assigned``), the
    robots wanted (one detection per missing robot of each subtask), the managed task's
    subtasks seen so far (``known``), whether all must execute together (``wait_all``: sync or
    sequential), when the request phase began, the RequestedFitness now asked and the first
    execute (times local s)."""

    slots: list[Slot] = field(default_factory=list)
    assigned: list[Assignment] = field(default_factory=list)
    wants: list[TargetDetection] = field(default_factory=list)
    known: dict[int, TargetDetection] = field(default_factory=dict)
    wait_all: bool = True
    request_start: float = 0.0
    requested_fitness: float = 0.0
    first_execute: float | None = None


@dataclass
class AuctionState:
    """One robot's auction state: role, phase, its one ``deadline`` (local s: a candidate's
    wait for the acknowledge, a worker's arrival or execution deadline, a manager's arrival
    deadline for its workers), its lock, and each side's memory."""

    role: Role = Role.FREE
    phase: Phase = Phase.NONE
    deadline: float = 0.0
    lock: Lock | None = None
    market: Market = field(default_factory=Market)
    commitment: Commitment = field(default_factory=Commitment)
    management: Management = field(default_factory=Management)


def released(state: AuctionState, until: float | None = None, root: int | None = None) -> None:
    """Back to free: no lock, no commitment, nothing managed. With ``root``, that task is
    avoided until ``until`` (local s)."""
    if root is not None:
        state.market.avoid[root] = until
    state.role, state.phase, state.lock = Role.FREE, Phase.NONE, None
    state.commitment = Commitment()
    state.management = Management()
