"""Fault injection as physics (thesis §6.5.3, Table 17).

Every fault acts through the interfaces normal operation uses: wheel actuator parameters
(motor degradation, ``backend.scale_motor``: gain and torque limit on MuJoCo, the speed-scale
equivalent on the kinematic backend), sensor health (obstacle-sensor range and dead sector,
noise; ``mjswarm.sensors.SensorHealth``), the communication unit (``sim.comm_ok``) and the
target-lock unit (``SensorHealth.target_lock_ok``, which the robot's perception carries: its
lock onto a task allocated by communication fails). Nothing here touches a controller, and
nothing in the allocation code knows a robot is faulty: it only sees the failures that follow
(§6.5.3, "the robot does not know").

The obstacle-avoidance fault is the sensor fault behind Table 17's "33 % speed while obstacle
avoidance is active" (a shorter range, down to none as in the shipped scenario, and a dead
sector), not a speed limit: the robot really hits obstacles and gets stuck (see
docs/thesis-notes.md, "Fault injection").

Faults of one robot compose: motor factors and range/noise scales multiply, the widest active
dead sector wins, and a target-lock or comm-unit fault holds while any such fault is active.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from mjswarm.controller_registry import AllocationObserver
from mjswarm.scenario import FaultSpec

__all__ = ["FaultInjector", "AllocationWatch", "split_by_windows"]

_WHEELS = {"both": (True, True), "left": (True, False), "right": (False, True)}
_SENSOR_KINDS = ("obstacle_avoidance", "sensor_noise")


@dataclass
class _Active:
    """A scheduled fault and when it was actually switched on and off (s, simulation time)."""

    spec: FaultSpec
    applied_at: float | None = None
    restored_at: float | None = None

    @property
    def on(self) -> bool:
        return self.applied_at is not None and self.restored_at is None


def split_by_windows(times: Sequence[float], windows: Sequence[Sequence[float]]) -> tuple[int, int]:
    """How many of ``times`` (s) fall inside any half-open window [t0, t1) and how many
    outside: (inside, outside)."""
    t = np.asarray(times, dtype=float)
    inside = np.zeros(len(t), dtype=bool)
    for t0, t1 in windows:
        inside |= (t >= t0) & (t < t1)
    return int(inside.sum()), int(len(t) - inside.sum())


class FaultInjector:
    """Applies a scenario's fault schedule at the start of each control tick.

    ``sim`` is the Simulation: it owns ``backend`` (``scale_motor``), ``sensors.health``,
    ``comm_ok`` (n,) bool and ``faulty`` (n,) bool (recorders only). Windows actually applied
    are recorded for the run's output.
    """

    def __init__(self, faults: Sequence[FaultSpec], sim: Any) -> None:
        self.sim = sim
        self.faults = [_Active(f) for f in faults]
        for f in faults:
            if f.robot >= sim.n:
                raise ValueError(f"fault on robot {f.robot}, but the swarm has {sim.n} robots")

    def apply(self, t: float) -> None:
        """Switch faults on at ``start`` and off at ``stop`` (time ``t`` in s) and set each
        touched robot's actuators and sensors from all of its active faults."""
        touched: set[int] = set()
        for f in self.faults:
            if f.applied_at is None and f.spec.start <= t < f.spec.stop:
                f.applied_at = t
                touched.add(f.spec.robot)
            elif f.on and t >= f.spec.stop:
                f.restored_at = t
                touched.add(f.spec.robot)
        for i in sorted(touched):
            self._set_robot(i)
        if touched:
            self.sim.faulty[:] = False
            for f in self.faults:
                if f.on:
                    self.sim.faulty[f.spec.robot] = True

    def _set_robot(self, i: int) -> None:
        """Robot ``i``'s motors, sensor health, target lock and comm unit from its active faults
        (nominal where none is active); only the channels its faults use are touched."""
        mine = [f for f in self.faults if f.spec.robot == i]
        active = [f.spec for f in mine if f.on]
        kinds = {f.spec.kind for f in mine}
        if "motor_degradation" in kinds:
            factor = np.ones(2)
            for s in active:
                if s.kind == "motor_degradation":
                    factor[np.array(_WHEELS[s.wheel])] *= s.magnitude
            for w in range(2):
                wheels = np.zeros(2, dtype=bool)
                wheels[w] = True
                self.sim.backend.scale_motor(i, wheels, float(factor[w]))
        if kinds.intersection(_SENSOR_KINDS):
            health = self.sim.sensors.health
            obstacle = [s for s in active if s.kind == "obstacle_avoidance"]
            health.obstacle_range_scale[i] = math.prod(s.magnitude for s in obstacle)
            widest = max(obstacle, key=lambda s: s.sector[1], default=None)
            health.dead_sector[i] = (
                (math.radians(widest.sector[0]), math.radians(widest.sector[1]))
                if widest is not None
                else (0.0, 0.0)
            )
            health.noise_scale[i] = math.prod(
                s.magnitude for s in active if s.kind == "sensor_noise"
            )
        # Table 19: the robot cannot lock onto tasks allocated to it by communication.
        self.sim.sensors.health.target_lock_ok[i] = not any(s.kind == "target_lock" for s in active)
        if "comm_unit" in kinds:
            self.sim.comm_ok[i] = not any(s.kind == "comm_unit" for s in active)

    def robot_windows(self, i: int, t_end: float) -> list[list[float]]:
        """Robot ``i``'s applied fault windows [t0, t1) s, an open one closed at ``t_end``."""
        return [
            [f.applied_at, f.restored_at if f.restored_at is not None else t_end]
            for f in self.faults
            if f.spec.robot == i and f.applied_at is not None
        ]

    def allocations_by_window(
        self, i: int, allocation_times: Sequence[float], t_end: float
    ) -> dict[str, int]:
        """Robot ``i``'s allocations inside and outside its fault windows, for summary.json."""
        inside, outside = split_by_windows(allocation_times, self.robot_windows(i, t_end))
        return {"inside": inside, "outside": outside}

    def windows(self) -> list[dict[str, Any]]:
        """Each fault with its configured and applied window (s), for summary.json."""
        out = []
        for f in self.faults:
            s = f.spec
            out.append(
                {
                    "robot": s.robot,
                    "kind": s.kind,
                    "magnitude": s.magnitude,
                    "wheel": s.wheel,
                    "sector_deg": list(s.sector),
                    "start": s.start,
                    "stop": None if math.isinf(s.stop) else s.stop,
                    "applied_at": f.applied_at,
                    "restored_at": f.restored_at,
                }
            )
        return out


class AllocationWatch:
    """Per-robot exclusion from allocation (F_success − F_failure < 0, §4.2.2.7, §6.5.3) and
    task allocations over time, read from the controller's ``observer`` each tick (times in
    s, simulation time; none for a controller without one). An allocation is a task the robot
    was acknowledged for (worker) or started to manage."""

    def __init__(self, n: int, observer: AllocationObserver | None) -> None:
        self.observer = observer
        self.n = n
        self.excluded_since: list[float | None] = [None] * n
        self.excluded_intervals: list[list[list[float]]] = [[] for _ in range(n)]
        self.allocations: list[list[float]] = [[] for _ in range(n)]  # times a robot was allocated
        self._allocated = np.zeros(n, dtype=int)
        self._open = np.zeros(n, dtype=bool)  # excluded_since[i] is not None

    def counts(self) -> tuple[np.ndarray, np.ndarray]:
        """Tasks allocated and tasks managed so far per robot, (n,) int each."""
        if self.observer is None:
            return np.zeros(self.n, dtype=int), np.zeros(self.n, dtype=int)
        return self.observer.allocation_counts()

    def update(self, t: float) -> None:
        """Read this tick (``t`` s): exclusions that began or ended, allocations made."""
        if self.observer is None:
            return
        net = self.observer.fitness_sums()
        stepped = ~np.isnan(net)  # NaN: the robot's planner has not stepped yet
        excluded = net < 0.0
        began = (stepped & excluded & ~self._open).nonzero()[0]
        ended = (stepped & ~excluded & self._open).nonzero()[0]
        for i in began.tolist():
            self.excluded_since[i] = t
        for i in ended.tolist():
            self.excluded_intervals[i].append([self.excluded_since[i], t])
            self.excluded_since[i] = None
        self._open[began] = True
        self._open[ended] = False
        allocated, managed = self.observer.allocation_counts()
        counts = allocated + managed
        for i in (stepped & (counts > self._allocated)).nonzero()[0].tolist():
            self.allocations[i].extend([t] * int(counts[i] - self._allocated[i]))
            self._allocated[i] = counts[i]

    def intervals(self, i: int, t_end: float) -> list[list[float]]:
        """Robot i's exclusion intervals [start, end] s, an open one closed at ``t_end``."""
        out = [list(iv) for iv in self.excluded_intervals[i]]
        if self.excluded_since[i] is not None:
            out.append([self.excluded_since[i], t_end])
        return out
