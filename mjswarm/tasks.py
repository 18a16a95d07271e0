"""Tasks in the world (thesis §4.1): deployment, execution progress and completion.

A task is a tree. Leaves are subtasks {τ, κ, Λ, Q}: they need ``kappa`` robots of primary type
``sensor_type`` present together for ``execution_time`` s. Composites combine subtasks:
*correlated* (each subtask on its own, §4.1.2), *synchronously correlated* (all subtasks
executing at the same time for Λ; an interruption restarts it, §4.1.3) and *sequentially
correlated* (subtask Q waits for Q − 1, §4.1.4). A subtask may itself be a composite
(nesting, which the thesis describes in §4.1.5 but never implemented); a sync composite's
subtasks are leaves. A top-level leaf is an uncorrelated task (§4.1.1).

A robot counts as present at a leaf only when it is within the arrival radius (horizontal
distance), of the leaf's sensor type and engaged on that leaf's id; the first κ to arrive are
its staff. Progress needs the whole staff continuously: losing it restarts the leaf (or the
sync composite) from zero. The world does not read messages: the protocol of §4.2 decides who
engages, this module only checks the physical conditions.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence

import numpy as np

from mjswarm.allocation_metrics import fairness
from mjswarm.scenario import TasksConfig, TaskSpec
from mjswarm.task_tree import TaskEvent, TaskNode, TaskSource, leaf_offsets

__all__ = ["TaskSource", "TaskEvent", "TaskManager"]

_PLACEMENT_TRIES = 500
_EPS = 1e-9


def _planar_d2(p: list[float], x: float, y: float) -> float:
    """Squared horizontal distance (m²) from ``p`` (x, y, ...) to (``x``, ``y``)."""
    dx = p[0] - x
    dy = p[1] - y
    return dx * dx + dy * dy


class TaskManager:
    """Deploys tasks and runs their execution in the world.

    ``region`` is the side of the square region in m (or an (x0, y0, x1, y1) rectangle);
    ``free_point(rng)`` samples an obstacle-free (x, y, z) point on the terrain; ``free_at``
    (optional) says which (x, y) points (k, 2) may hold a source, so that every subtask of
    a composite, placed ``spread`` m around the task's point, is free as well (§4.1);
    ``height_at`` (optional) gives the terrain height at (x, y) for fixed positions and for
    those subtasks (0 when absent).
    Tasks are deployed at construction; the first ``step`` returns their spawn events.
    """

    def __init__(
        self,
        config: TasksConfig,
        region: float | Sequence[float],
        rng: np.random.Generator,
        free_point: Callable[[np.random.Generator], np.ndarray],
        height_at: Callable[[float, float], float] | None = None,
        free_at: Callable[[np.ndarray], np.ndarray] | None = None,
    ) -> None:
        self.config = config
        self.region = (
            (0.0, 0.0, float(region), float(region))
            if np.isscalar(region)
            else tuple(map(float, region))
        )
        self.rng = rng
        self.free_point = free_point
        self.height_at = height_at
        self.free_at = free_at
        self._next_id = 1
        self._roots: list[TaskNode] = []
        self._leaves: dict[int, TaskNode] = {}
        self._pending: list[TaskEvent] = []
        self.version = 0  # changes whenever sources() would (spawn, completion, removal)
        self._sources: list[TaskSource] | None = None  # sources() of this version
        self.completed = np.zeros(0, dtype=np.int64)
        self.completion_log: list[tuple[float, int, int, int]] = []  # (t, robot, leaf, root)
        self._counts = {
            "spawned": 0,
            "completed_tasks": 0,
            "completed_subtasks": 0,
            "restarts": 0,
            "timeouts": 0,
        }
        self._completion_times: list[float] = []
        for spec in config.specs:
            for k in range(spec.count):
                self._spawn(spec, 0.0, spec.positions[k] if config.deployment == "fixed" else None)

    # -- deployment -------------------------------------------------------------------------

    def _new_id(self) -> int:
        self._next_id += 1
        return self._next_id - 1

    def _build(self, spec: TaskSpec, parent: TaskNode | None, order: int) -> TaskNode:
        node = TaskNode(self._new_id(), spec.kind, spec, parent, order)
        q = 0
        for sub in spec.subtasks:
            for _ in range(sub.count):
                q += 1
                node.children.append(self._build(sub, node, q if spec.kind == "sequential" else 0))
        if spec.kind == "sync":
            node.execution_time = max(c.execution_time for c in node.children)
        return node

    def _inside(self, p: np.ndarray) -> bool:
        x0, y0, x1, y1 = self.config.region if self.config.deployment == "regional" else self.region
        return bool(x0 <= p[0] <= x1 and y0 <= p[1] <= y1)

    def _sample_position(self, offsets: np.ndarray) -> np.ndarray:
        """A free point (regional: inside the region) at least ``min_separation`` m from every
        other task whose leaves, at ``offsets`` (k, 3) m from it, are free too; when none is
        at that separation the farthest candidate tried."""
        others = np.array([r.position[:2] for r in self._roots]).reshape(-1, 2)
        spread = bool(np.any(offsets))
        best, best_gap = None, -1.0
        for _ in range(_PLACEMENT_TRIES):
            p = np.asarray(self.free_point(self.rng), dtype=float).reshape(3)
            if not self._inside(p):
                continue
            if (
                spread
                and self.free_at is not None
                and not all(self.free_at(p[:2] + offsets[:, :2]))
            ):
                continue
            gap = float(np.min(np.linalg.norm(others - p[:2], axis=1))) if len(others) else math.inf
            if gap >= self.config.min_separation:
                return p
            if gap > best_gap:
                best, best_gap = p, gap
        if best is None:
            raise RuntimeError(f"no free point found inside the task region {self.config.region}")
        return best

    def _spawn(
        self, spec: TaskSpec, t: float, fixed: tuple[float, float] | None = None
    ) -> TaskNode:
        root = self._build(spec, None, 0)
        leaves = root.leaves()
        offsets = leaf_offsets(len(leaves), self.config.spread)
        if fixed is not None:
            z = self.height_at(*fixed) if self.height_at is not None else 0.0
            root.position = np.array([fixed[0], fixed[1], z], dtype=float)
        else:
            root.position = self._sample_position(offsets)
        root.spawn_time = t
        root.leaf_nodes = leaves
        for leaf, offset in zip(leaves, offsets, strict=True):
            leaf.position = root.position + offset
            if offset.any() and self.height_at is not None:  # on its own ground
                leaf.position[2] = self.height_at(leaf.position[0], leaf.position[1])
            self._leaves[leaf.id] = leaf
        self._roots.append(root)
        self._changed()
        self._counts["spawned"] += 1
        self._pending.append(TaskEvent("spawn", t, root.id, root.id))
        return root

    def _changed(self) -> None:
        """A root appeared or left, or a node became done: ``sources()`` must be rebuilt."""
        self.version += 1
        self._sources = None

    def _set_done(self, node: TaskNode) -> None:
        """Mark ``node`` done (the only way a node becomes done)."""
        node.done = True
        self._changed()

    # -- queries ----------------------------------------------------------------------------

    def sources(self) -> list[TaskSource]:
        """Every leaf that is not done, with its readiness (§4.1.4). Built once per ``version``;
        the sources' positions are read-only."""
        if self._sources is None:
            out: list[TaskSource] = []
            for root in self._roots:
                self._collect(root, True, out)
            for src in out:
                src.position.flags.writeable = False
            self._sources = out
        return list(self._sources)

    def _collect(self, node: TaskNode, ready: bool, out: list[TaskSource]) -> None:
        if node.done:
            return
        if node.kind == "uncorrelated":
            out.append(
                TaskSource(
                    node.id,
                    node.root.id,
                    node.leaf_kind,
                    node.sensor_type,
                    node.kappa,
                    node.execution_time,
                    node.order,
                    ready,
                    node.position.copy(),
                )
            )
            return
        for child in node.children:
            self._collect(child, ready and self._predecessors_done(child), out)

    @staticmethod
    def _predecessors_done(child: TaskNode) -> bool:
        parent = child.parent
        if parent is None or parent.kind != "sequential":
            return True
        return all(c.done for c in parent.children if c.order < child.order)

    def progress(self, task_id: int) -> float:
        """Execution time (s) a leaf has accumulated (its sync parent's, under sync)."""
        leaf = self._leaves[task_id]
        return (
            leaf.parent.progress
            if leaf.parent is not None and leaf.parent.kind == "sync"
            else leaf.progress
        )

    @property
    def active_count(self) -> int:
        """Roots deployed and not complete."""
        return len(self._roots)

    # -- execution --------------------------------------------------------------------------

    def step(
        self,
        t: float,
        dt: float,
        positions: np.ndarray,
        sensor_types: np.ndarray,
        engaged: Sequence[int | None],
    ) -> list[TaskEvent]:
        """Advance every task by ``dt`` s at time ``t`` s given the robots' ``positions`` (n, 3) m,
        primary ``sensor_types`` (n,) and the (sub)task id each is ``engaged`` on (or None)."""
        positions = np.asarray(positions, dtype=float)
        n = len(positions)
        if len(self.completed) < n:
            self.completed = np.concatenate(
                [self.completed, np.zeros(n - len(self.completed), dtype=np.int64)]
            )
        events, self._pending = self._pending, []
        by_leaf: dict[int, list[int]] = {}
        for i, task_id in enumerate(engaged):
            if task_id is not None and task_id in self._leaves:
                by_leaf.setdefault(task_id, []).append(i)
        xy = positions[:, :2].tolist() if by_leaf else []
        types = np.asarray(sensor_types).tolist()
        busy = {self._leaves[task_id].root for task_id in by_leaf}
        for root in list(self._roots):
            if not self._idle(root, busy):
                self._step_root(root, t, dt, xy, types, by_leaf, events)
        return events

    @staticmethod
    def _idle(root: TaskNode, busy: set[TaskNode]) -> bool:
        """True when stepping ``root`` would change nothing: no robot is engaged on it (it is
        not in ``busy``), nobody was present after its last step (``engaged_since`` None, so
        no progress is left to restart either) and no released robot awaits unbanning. Then
        nobody can be present, so there is no staff, progress, restart or timeout."""
        return root not in busy and root.engaged_since is None and not root.banned

    def _step_root(
        self,
        root: TaskNode,
        t: float,
        dt: float,
        xy: list[list[float]],
        types: list[int],
        by_leaf: dict[int, list[int]],
        events: list[TaskEvent],
    ) -> None:
        """One root's presence, staff, progress and timeout at time ``t`` s; ``xy`` the robots'
        horizontal positions (m) and ``types`` their primary sensor types."""
        leaves = [leaf for leaf in root.leaf_nodes if not leaf.done]
        engaged_here = {i for leaf in leaves for i in by_leaf.get(leaf.id, ())}
        root.banned &= engaged_here  # a released robot counts again once it disengaged
        r2 = self.config.arrival_radius**2
        for leaf in leaves:
            ids = [
                i
                for i in by_leaf.get(leaf.id, ())
                if i not in root.banned and types[i] == leaf.sensor_type
            ]
            if ids:
                px, py = leaf.position[:2].tolist()
                ids = [i for i in ids if _planar_d2(xy[i], px, py) <= r2]
            leaf.present = {i: leaf.present.get(i, t) for i in ids}
            leaf.staff = tuple(
                sorted(leaf.present, key=lambda i: (leaf.present[i], i))[: leaf.kappa]
            )
        anyone = any(leaf.present for leaf in leaves)
        if anyone and root.engaged_since is None:
            root.engaged_since = t
        elif not anyone:
            root.engaged_since = None
        self._advance(root, True, t, dt, events)
        if root.done:
            self._finish(root, t, events)
        elif (
            root.engaged_since is not None and t - root.engaged_since >= self.config.timeout - _EPS
        ):
            robots = tuple(sorted({i for leaf in leaves for i in leaf.present}))
            self._reset(root)
            root.banned |= set(robots)
            root.engaged_since = None
            self._counts["timeouts"] += 1
            events.append(TaskEvent("timeout", t, root.id, root.id, robots))

    def _advance(
        self, node: TaskNode, ready: bool, t: float, dt: float, events: list[TaskEvent]
    ) -> None:
        if node.done:
            return
        if node.kind in ("uncorrelated", "sync"):
            group = [node] if node.kind == "uncorrelated" else node.children
            staffed = ready and all(len(leaf.staff) >= leaf.kappa for leaf in group)
            robots = tuple(i for leaf in group for i in leaf.staff)
            if staffed:
                if node.progress == 0.0:
                    events.append(TaskEvent("progress", t, node.id, node.root.id, robots))
                node.progress += dt
                if node.progress >= node.execution_time - _EPS:
                    for leaf in group:
                        self._complete_leaf(leaf, t, events)
                    self._set_done(node)
                    if node.kind == "sync" and node.parent is not None:
                        events.append(
                            TaskEvent("complete", t, node.id, node.root.id, robots, node.progress)
                        )
            elif node.progress > 0.0:  # §4.1.3: an interruption restarts the (sync) task
                events.append(TaskEvent("restart", t, node.id, node.root.id, robots, node.progress))
                self._counts["restarts"] += 1
                node.progress = 0.0
            return
        for child in node.children:
            self._advance(child, ready and self._predecessors_done(child), t, dt, events)
        if all(c.done for c in node.children):
            self._set_done(node)
            if node.parent is not None:
                events.append(TaskEvent("complete", t, node.id, node.root.id))

    def _complete_leaf(self, leaf: TaskNode, t: float, events: list[TaskEvent]) -> None:
        self._set_done(leaf)
        progress = (
            leaf.parent.progress
            if leaf.parent is not None and leaf.parent.kind == "sync"
            else leaf.progress
        )
        for i in leaf.staff:
            self.completed[i] += 1
            self.completion_log.append((t, i, leaf.id, leaf.root.id))
        self._counts["completed_subtasks"] += 1
        self._leaves.pop(leaf.id, None)
        if leaf.parent is not None:  # a root leaf's completion is reported by _finish
            events.append(TaskEvent("complete", t, leaf.id, leaf.root.id, leaf.staff, progress))

    def _reset(self, node: TaskNode) -> None:
        if node.done:
            return
        node.progress = 0.0
        node.present = {}
        node.staff = ()
        for child in node.children:
            self._reset(child)

    def _finish(self, root: TaskNode, t: float, events: list[TaskEvent]) -> None:
        robots = tuple(sorted({i for leaf in root.leaves() for i in leaf.staff}))
        events.append(TaskEvent("complete", t, root.id, root.id, robots, t - root.spawn_time))
        self._roots.remove(root)
        self._changed()
        self._counts["completed_tasks"] += 1
        self._completion_times.append(t - root.spawn_time)
        if self.config.deployment == "constant_density" or self.config.respawn:
            fixed = (
                (float(root.position[0]), float(root.position[1]))
                if self.config.deployment == "fixed"
                else None
            )
            self._spawn(root.spec, t, fixed)
            events.append(self._pending.pop())

    # -- reporting --------------------------------------------------------------------------

    def summary(self) -> dict:
        """The "tasks" object of summary.json."""
        times = self._completion_times
        return {
            **self._counts,
            "active": len(self._roots),
            "per_robot_completed": self.completed.tolist(),
            "fairness": fairness(self.completed) if self.completed.sum() > 0 else None,
            "mean_time_to_complete": float(np.mean(times)) if times else None,
        }
