"""The scenario's task sections: the tasks and their deployment (``[tasks]``, thesis §4.1) and
the market-based allocation that shares them out (``[allocation]``, §4.2.2).

Lengths in m, times in s; each number's range is in ``mjswarm.scenario_limits``.
``mjswarm.scenario`` assembles the sections into a Scenario.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Literal

from mjswarm.config_schema import rng
from mjswarm.scenario_limits import (
    MAX_DURATION,
    MAX_MAGNITUDE,
    MAX_SENSOR_TYPE,
    MAX_TASKS,
    MAX_WORLD_SIZE,
)

TaskKindName = Literal["uncorrelated", "correlated", "sync", "sequential"]


@dataclass(frozen=True)
class TaskSpec:
    """One kind of task (thesis §4.1): a leaf {τ, κ, Λ} or a composite of subtasks.

    ``kind`` ``uncorrelated`` is a leaf: ``sensor_type`` τ (the primary-sensor type that serves
    it), ``kappa`` κ robots needed together (1 for a top-level uncorrelated task) and
    ``execution_time`` Λ s. ``correlated`` (subtasks done asynchronously, §4.1.2), ``sync``
    (all subtasks executed at the same time for Λ, §4.1.3) and ``sequential`` (subtasks in
    order Q = their position in ``subtasks``, §4.1.4) are composites of ``subtasks``; a
    subtask may itself be a composite (nesting), except under ``sync``, whose subtasks are
    leaves. ``count`` is how many such tasks are deployed (as a subtask: how many copies).
    ``positions`` (x, y) m are used by the ``fixed`` deployment, one per task.
    """

    kind: TaskKindName = "uncorrelated"
    count: int = field(default=1, metadata=rng(ge=0, le=MAX_TASKS))
    sensor_type: int = field(default=0, metadata=rng(ge=0, le=MAX_SENSOR_TYPE))
    kappa: int = field(default=1, metadata=rng(ge=1, le=5000))
    execution_time: float = field(default=30.0, metadata=rng(gt=0, le=MAX_DURATION))
    subtasks: tuple[TaskSpec, ...] = ()
    positions: tuple[tuple[float, float], ...] = field(
        default=(), metadata=rng(ge=0, le=MAX_WORLD_SIZE)
    )

    def check(self) -> list[tuple[str, str]]:
        if self.kind == "uncorrelated" and self.subtasks:
            return [("subtasks", "expected none for an uncorrelated (leaf) task")]
        if self.kind != "uncorrelated" and sum(s.count for s in self.subtasks) < 1:
            return [("subtasks", f"expected at least one subtask for a {self.kind} task")]
        if self.kind == "sync" and any(s.kind != "uncorrelated" for s in self.subtasks):
            return [("subtasks", "expected leaf (uncorrelated) subtasks under a sync task")]
        return []


@dataclass(frozen=True)
class TasksConfig:
    """Tasks and their deployment (§4.1, §6.3, §6.5.1).

    ``deployment``: ``fixed`` (each spec's ``positions``), ``random`` (uniform, obstacle-free,
    at least ``min_separation`` m apart, §6.3: 10), ``regional`` (like random inside
    ``region`` = (x0, y0, x1, y1) m, e.g. the right quarter of Fig 72) or ``constant_density``
    (random, and a new task appears at random whenever one completes, §6.5.1). ``respawn``
    also replaces completed tasks under the other deployments. A robot executes a subtask only
    within ``arrival_radius`` m of it; a composite's subtasks are placed ``spread`` m around its
    position. A task not completed ``timeout`` s after a robot first engaged it is released
    (its progress is reset and the robots at it are let go).
    """

    specs: tuple[TaskSpec, ...] = ()
    deployment: Literal["fixed", "random", "regional", "constant_density"] = "constant_density"
    respawn: bool = False
    min_separation: float = field(default=10.0, metadata=rng(ge=0, le=MAX_WORLD_SIZE))
    region: tuple[float, float, float, float] | None = field(
        default=None, metadata=rng(ge=0, le=MAX_WORLD_SIZE)
    )
    arrival_radius: float = field(default=2.5, metadata=rng(gt=0, le=MAX_WORLD_SIZE))
    spread: float = field(default=2.5, metadata=rng(ge=0, le=MAX_WORLD_SIZE))
    timeout: float = field(default=math.inf, metadata=rng(gt=0, le=MAX_DURATION, inf=True))

    def check(self) -> list[tuple[str, str]]:
        for i, spec in enumerate(self.specs):
            if spec.kind == "uncorrelated" and spec.kappa != 1:
                return [
                    (
                        f"specs[{i}].kappa",
                        f"expected 1 for an uncorrelated task (§4.1.1), got {spec.kappa}",
                    )
                ]
            if self.deployment == "fixed" and len(spec.positions) != spec.count:
                return [
                    (
                        f"specs[{i}].positions",
                        f"expected {spec.count} (x, y) positions for deployment = 'fixed', got {len(spec.positions)}",
                    )
                ]
        if self.deployment == "regional":
            if self.region is None:
                return [("region", "expected (x0, y0, x1, y1) for deployment = 'regional'")]
            x0, y0, x1, y1 = self.region
            if x1 <= x0 or y1 <= y0:
                return [("region", "expected (x0, y0, x1, y1) with x1 > x0 and y1 > y0")]
        return []


@dataclass(frozen=True)
class AllocationConfig:
    """Market-based task allocation (§4.2.2) and fitness (§4.2.2.7).

    ``fitness``: parameter preset, ``table12`` (§6.5.1) or ``table6`` (§4.2.2.7.4; the
    fault-tolerance runs of §6.5.3 match it). ``terms``: ``all`` six fitness functions, or only
    ``target_reaching`` frequency, ``coverage`` or ``distance`` (Tables 13-16).
    A task request (TRP) expires ``trp_expiration`` s after it is sent; with a subtask
    unanswered the manager re-announces with RequestedFitness lowered by ``fitness_decrement``
    (first announced at ``request_fitness``) until ``request_timeout`` s have passed, then
    releases the task and avoids it for ``avoid_time`` s. A worker candidate buffers requests for
    ``response_delay`` s before answering the best one and waits ``ack_wait`` s past its
    expiration for the acknowledge. An acknowledged worker must arrive within
    ``arrival_timeout`` s; a task must complete within ``execution_timeout`` s of its first
    execute command. Workers report every ``report_period`` s. A robot counts itself at a task
    within ``arrive_distance`` m (keep it below ``tasks.arrival_radius``: 2.3 m leaves 0.2 m
    for the sensor's slant distance; a worker held off by obstacles and its manager's
    separation force settles ~2 m out, docs/thesis-notes.md). An obstacle encounter
    ends after ``avoidance_clear_time`` s without obstacle points (a success if it had no
    contact). Robot clocks are offset uniformly in ±``clock_offset_spread`` s.
    """

    fitness: Literal["table12", "table6"] = "table12"
    terms: Literal["all", "target_reaching", "coverage", "distance"] = "all"
    trp_expiration: float = field(default=2.0, metadata=rng(gt=0, le=MAX_DURATION))
    fitness_decrement: float = field(default=2.0, metadata=rng(ge=0, le=MAX_MAGNITUDE))
    request_fitness: float = field(default=0.0, metadata=rng(ge=-MAX_MAGNITUDE, le=MAX_MAGNITUDE))
    request_timeout: float = field(default=30.0, metadata=rng(gt=0, le=MAX_DURATION))
    avoid_time: float = field(default=60.0, metadata=rng(ge=0, le=MAX_DURATION))
    response_delay: float = field(default=0.2, metadata=rng(ge=0, le=MAX_DURATION))
    ack_wait: float = field(default=1.0, metadata=rng(ge=0, le=MAX_DURATION))
    arrival_timeout: float = field(default=60.0, metadata=rng(gt=0, le=MAX_DURATION))
    execution_timeout: float = field(default=300.0, metadata=rng(gt=0, le=MAX_DURATION))
    report_period: float = field(default=1.0, metadata=rng(gt=0, le=MAX_DURATION))
    arrive_distance: float = field(default=2.3, metadata=rng(gt=0, le=MAX_WORLD_SIZE))
    avoidance_clear_time: float = field(default=1.0, metadata=rng(gt=0, le=MAX_DURATION))
    clock_offset_spread: float = field(default=5.0, metadata=rng(ge=0, le=MAX_DURATION))

    def check(self) -> list[tuple[str, str]]:
        if self.response_delay >= self.trp_expiration:
            return [
                (
                    "response_delay",
                    f"expected less than trp_expiration {self.trp_expiration}, got {self.response_delay}",
                )
            ]
        if self.request_timeout < self.trp_expiration:
            return [
                (
                    "request_timeout",
                    f"expected at least trp_expiration {self.trp_expiration}, got {self.request_timeout}",
                )
            ]
        return []
