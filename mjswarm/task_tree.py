"""A task as the world holds it (thesis §4.1): the tree of :class:`TaskNode` (leaves are
subtasks {τ, κ, Λ, Q}; composites correlated, sync or sequential), and what the world says of
it: :class:`TaskSource` (a detectable leaf, the world side of a ``TargetDetection``) and
:class:`TaskEvent`. Times in s, positions in m. :mod:`mjswarm.tasks` deploys and runs them."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np

from mjswarm.scenario import TaskSpec
from mjswarm.types import TaskKind

__all__ = ["KINDS", "TaskSource", "TaskEvent", "TaskNode", "leaf_offsets"]

KINDS = {  # a composite's kind in the scenario → the kind its leaves report
    "uncorrelated": TaskKind.UNCORRELATED,
    "correlated": TaskKind.CORRELATED,
    "sync": TaskKind.SYNC_CORRELATED,
    "sequential": TaskKind.SEQ_CORRELATED,
}


@dataclass(frozen=True)
class TaskSource:
    """A detectable (not done) leaf: the world-side fields of a ``TargetDetection``.

    ``kind`` is the kind of the composite the leaf belongs to (UNCORRELATED for a top-level
    leaf); ``order`` its Q in a sequential parent (1-based, 0 otherwise); ``ready`` False while
    a predecessor is not done; ``position`` (3,) m.
    """

    task_id: int
    root_id: int
    kind: TaskKind
    sensor_type: int
    kappa: int
    execution_time: float
    order: int
    ready: bool
    position: np.ndarray


@dataclass(frozen=True)
class TaskEvent:
    """Something that happened to a task node at ``time`` s.

    ``kind``: ``spawn`` (a root appeared), ``progress`` (a leaf or sync composite became fully
    staffed and started executing), ``complete``, ``restart`` (staff lost, progress reset),
    ``timeout`` (a root released, §4.1.3). ``robots`` are those involved; ``progress`` the
    execution time (s) accumulated when it happened.
    """

    kind: Literal["spawn", "progress", "complete", "restart", "timeout"]
    time: float
    task_id: int
    root_id: int
    robots: tuple[int, ...] = ()
    progress: float = 0.0


class TaskNode:
    """A task tree node (mutable world state; never handed to controllers)."""

    __slots__ = (
        "id",
        "root",
        "parent",
        "kind",
        "sensor_type",
        "kappa",
        "execution_time",
        "order",
        "children",
        "position",
        "done",
        "progress",
        "present",
        "staff",
        "spec",
        "spawn_time",
        "engaged_since",
        "banned",
        "leaf_nodes",
    )

    def __init__(
        self, node_id: int, kind: str, spec: TaskSpec, parent: TaskNode | None, order: int
    ) -> None:
        self.id = node_id
        self.kind = kind
        self.spec = spec
        self.parent = parent
        self.root: TaskNode = parent.root if parent is not None else self
        self.sensor_type = spec.sensor_type
        self.kappa = spec.kappa
        self.execution_time = spec.execution_time
        self.order = order
        self.children: list[TaskNode] = []
        self.position = np.zeros(3)
        self.done = False
        self.progress = 0.0
        self.present: dict[int, float] = {}  # robot -> time it arrived (leaves)
        self.staff: tuple[int, ...] = ()
        self.spawn_time = 0.0
        self.engaged_since: float | None = None  # roots: first engagement, for the timeout
        self.banned: set[int] = set()  # roots: robots released by a timeout until they disengage
        self.leaf_nodes: list[TaskNode] = []  # roots: leaves(), set once the tree is built

    def leaves(self) -> list[TaskNode]:
        if self.kind == "uncorrelated":
            return [self]
        return [leaf for child in self.children for leaf in child.leaves()]

    @property
    def leaf_kind(self) -> TaskKind:
        return KINDS[self.parent.kind] if self.parent is not None else TaskKind.UNCORRELATED


def leaf_offsets(k: int, spread: float) -> np.ndarray:
    """Where the ``k`` leaves of a task sit around its point: (k, 3) m offsets on a circle of
    ``spread`` m (all at the point for one leaf or no spread)."""
    if k == 1 or spread == 0:
        return np.zeros((k, 3))
    angles = [2.0 * math.pi * q / k for q in range(k)]
    return spread * np.array([[math.cos(a), math.sin(a), 0.0] for a in angles])
