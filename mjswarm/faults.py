"""Fault injection as physics (thesis §6.5.3, Table 17).

Every fault acts through the interfaces normal operation uses: wheel actuator parameters
(motor degradation), sensor health (obstacle-sensor range and dead sector, noise), the
communication unit, and the planner's target-lock step. Nothing in the allocation code knows
a robot is faulty: it only sees the failures that follow (§6.5.3, "the robot does not know").
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from mjswarm.scenario import FaultSpec

_WHEELS = {"both": (True, True), "left": (True, False), "right": (False, True)}


@dataclass
class _Active:
    spec: FaultSpec
    applied_at: float | None = None
    restored_at: float | None = None


class FaultInjector:
    """Applies a scenario's fault schedule at the start of each control tick.

    ``sim`` is the Simulation (it owns the backend, sensors, communication-unit mask and
    planners). Windows actually applied are recorded for the run's output.
    """

    def __init__(self, faults: Sequence[FaultSpec], sim: Any) -> None:
        self.sim = sim
        self.faults = [_Active(f) for f in faults]
        self._lock_blocked = np.zeros(sim.n, dtype=bool)
        for i, planner in enumerate(sim.planners):
            planner.lock_ok = self._lock_predicate(i)

    def _lock_predicate(self, i: int):
        blocked = self._lock_blocked

        def lock_ok(t: float, task_id: int, allocated: bool) -> bool:
            # Table 19: the robot cannot lock onto tasks allocated to it by communication.
            return not (allocated and blocked[i])

        return lock_ok

    def apply(self, t: float) -> None:
        """Switch faults on at ``start`` and off at ``stop`` (time ``t`` in s); keeps
        ``sim.faulty`` (n,) bool — any fault active — for recorders (the robots never see it)."""
        changed = False
        for f in self.faults:
            on = f.spec.start <= t < f.spec.stop
            if on and f.applied_at is None:
                self._set(f.spec, True)
                f.applied_at = t
                changed = True
            elif not on and f.applied_at is not None and f.restored_at is None and t >= f.spec.stop:
                self._set(f.spec, False)
                f.restored_at = t
                changed = True
        if changed:
            self.sim.faulty[:] = False
            for f in self.faults:
                if f.applied_at is not None and f.restored_at is None:
                    self.sim.faulty[f.spec.robot] = True

    def _set(self, spec: FaultSpec, on: bool) -> None:
        sim, i = self.sim, spec.robot
        health = sim.sensors.health
        if spec.kind == "motor_degradation":
            factor = spec.magnitude if on else 1.0
            sim.backend.scale_motor(i, np.array(_WHEELS[spec.wheel]), factor)
        elif spec.kind == "obstacle_avoidance":
            health.obstacle_range_scale[i] = spec.magnitude if on else 1.0
            start, width = spec.sector
            health.dead_sector[i] = (math.radians(start), math.radians(width)) if on else (0.0, 0.0)
        elif spec.kind == "target_lock":
            self._lock_blocked[i] = on
        elif spec.kind == "comm_unit":
            sim.comm_ok[i] = not on
        elif spec.kind == "sensor_noise":
            health.noise_scale[i] = spec.magnitude if on else 1.0

    def windows(self) -> list[dict[str, Any]]:
        """Each fault with its configured and applied window (s), for summary.json."""
        out = []
        for f in self.faults:
            s = f.spec
            out.append({"robot": s.robot, "kind": s.kind, "magnitude": s.magnitude, "wheel": s.wheel,
                        "sector_deg": list(s.sector), "start": s.start,
                        "stop": None if math.isinf(s.stop) else s.stop,
                        "applied_at": f.applied_at, "restored_at": f.restored_at})
        return out


class AllocationWatch:
    """Per-robot exclusion from allocation (F_success − F_failure < 0, §4.2.2.7) and task
    allocations over time, observed from the planners each tick."""

    def __init__(self, planners: Sequence[Any]) -> None:
        self.planners = planners
        n = len(planners)
        self.excluded_since: list[float | None] = [None] * n
        self.excluded_intervals: list[list[list[float]]] = [[] for _ in range(n)]
        self.allocations: list[list[float]] = [[] for _ in range(n)]  # times a robot was allocated
        self._allocated = np.zeros(n, dtype=int)

    def update(self, t: float) -> None:
        for i, p in enumerate(self.planners):
            terms = getattr(p, "terms", None)  # set by the planner's first step
            if terms is None:
                continue
            excluded = terms.net < 0.0
            if excluded and self.excluded_since[i] is None:
                self.excluded_since[i] = t
            elif not excluded and self.excluded_since[i] is not None:
                self.excluded_intervals[i].append([self.excluded_since[i], t])
                self.excluded_since[i] = None
            count = p.stats["allocated"] + p.stats["managed"]
            if count > self._allocated[i]:
                self.allocations[i].extend([t] * int(count - self._allocated[i]))
                self._allocated[i] = count

    def intervals(self, i: int, t_end: float) -> list[list[float]]:
        """Robot i's exclusion intervals [start, end] s, an open one closed at ``t_end``."""
        out = [list(iv) for iv in self.excluded_intervals[i]]
        if self.excluded_since[i] is not None:
            out.append([self.excluded_since[i], t_end])
        return out
