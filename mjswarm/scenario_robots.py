"""The scenario's robot sections: the swarm (``[swarm]``: count, start, primary types, drive
limits), its sensors (``[sensors]``), the controller they run (``[controller]``), the
communication medium (``[comms]``) and injected faults (``[[faults]]``).

Lengths in m, speeds in m/s, angles in degrees, times in s; each number's range is in
``mjswarm.scenario_limits``. ``mjswarm.scenario`` assembles the sections into a Scenario.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Literal

from mjswarm.config_schema import rng
from mjswarm.scenario_limits import (
    MAX_ANGLE,
    MAX_DURATION,
    MAX_RANGE,
    MAX_SENSOR_TYPE,
    MAX_WORLD_SIZE,
    MIN_RANGE,
)


@dataclass(frozen=True)
class SwarmConfig:
    """``count`` robots. ``start``: ``center`` (a compact grid at the region centre, Table 11),
    ``random`` (uniform, obstacle-free) or ``fixed`` (``positions``, m). ``primary_types`` are
    cycled over robots (a robot's role, §3.1); ``comm_units`` likewise (True: has one).
    ``max_speed`` m/s (Table 8: 2.5), ``max_turn_rate`` rad/s."""

    count: int = field(default=5, metadata=rng(ge=1, le=5000))
    start: Literal["center", "random", "fixed"] = "center"
    positions: tuple[tuple[float, float], ...] = field(
        default=(), metadata=rng(ge=0, le=MAX_WORLD_SIZE)
    )
    spacing: float = field(default=2.0, metadata=rng(gt=0, le=MAX_WORLD_SIZE))
    start_yaw: float | None = field(default=None, metadata=rng(ge=-MAX_ANGLE, le=MAX_ANGLE))
    primary_types: tuple[int, ...] = field(default=(0,), metadata=rng(ge=0, le=MAX_SENSOR_TYPE))
    comm_units: tuple[bool, ...] = (True,)
    max_speed: float = field(default=2.5, metadata=rng(gt=0, le=10))
    max_turn_rate: float = field(default=3.0, metadata=rng(gt=0, le=100))

    def check(self) -> list[tuple[str, str]]:
        if self.start == "fixed" and len(self.positions) != self.count:
            return [
                (
                    "positions",
                    f"expected {self.count} (x, y) positions for start = 'fixed', got {len(self.positions)}",
                )
            ]
        if not self.primary_types:
            return [("primary_types", "expected at least one primary sensor type")]
        if not self.comm_units:
            return [("comm_units", "expected at least one value")]
        return []


@dataclass(frozen=True)
class SensorsConfig:
    """Sensor ranges in m: primary ``psr`` (thesis: 10), obstacle detector ``odsr``, robot
    separation detector ``rsdsr``. ``noise`` is the Gaussian range σ as a fraction of the range
    (§5.5: 0.05). ``obstacle_rays`` rays in the obstacle-sensor fan, ``slope_limit`` degrees
    (α_s_thr, §3.2.3.7); None (the default): the steepest slope the robot model can climb,
    ``mjswarm.robot_limits`` (20.5° for models/robots/diffdrive.xml), filled in when the
    simulation is built. ``primary_los``: what blocks the primary sensor's line of sight to a
    task source — ``terrain`` only (§5.5, "searching intersection of LOS line and terrain": the
    thesis's model, used to validate against it) or ``terrain_and_obstacles`` (a camera or a
    short-range radio tag that obstacles also hide)."""

    psr: float = field(default=10.0, metadata=rng(ge=MIN_RANGE, le=MAX_RANGE))
    odsr: float = field(default=5.0, metadata=rng(ge=MIN_RANGE, le=MAX_RANGE))
    rsdsr: float = field(default=8.0, metadata=rng(ge=MIN_RANGE, le=MAX_RANGE))
    noise: float = field(default=0.05, metadata=rng(ge=0, lt=1))
    obstacle_rays: int = field(default=32, metadata=rng(ge=1, le=1024))
    slope_limit: float | None = field(default=None, metadata=rng(gt=0, lt=90))
    primary_los: Literal["terrain", "terrain_and_obstacles"] = "terrain"


@dataclass(frozen=True)
class ControllerConfig:
    """``name``: the registered controller every robot runs (``mjswarm.controller_registry``;
    an unknown name fails when the simulation is built) — ``behavior`` (the thesis's hybrid
    behavior-based brain with the auction planner, default), ``waypoint`` (a simple built-in
    one that drives through ``waypoints``, m) or ``wander`` (random waypoints across the
    region: the benchmark's light load). ``strategy`` picks the behavior coordination (§5.3)."""

    name: str = "behavior"
    strategy: Literal["hybrid", "subsumption", "motor_schema"] = "hybrid"
    waypoints: tuple[tuple[float, float], ...] = field(
        default=(), metadata=rng(ge=0, le=MAX_WORLD_SIZE)
    )
    waypoint_tolerance: float = field(default=0.5, metadata=rng(gt=0, le=MAX_WORLD_SIZE))


@dataclass(frozen=True)
class CommsConfig:
    """Communication medium (§5.4: perfect and unbounded by default). ``range`` m (Table 11:
    50); ``loss`` probability; ``latency`` s; ``bandwidth`` messages per robot per tick
    (0 = unbounded); ``corruption`` probability a message is corrupted (fails its checksum);
    ``blocking``: obstacles/terrain block messages."""

    range: float = field(default=50.0, metadata=rng(ge=0, le=MAX_RANGE))
    loss: float = field(default=0.0, metadata=rng(ge=0, le=1))
    latency: float = field(default=0.0, metadata=rng(ge=0, le=MAX_DURATION))
    bandwidth: int = field(default=0, metadata=rng(ge=0, le=1_000_000))
    corruption: float = field(default=0.0, metadata=rng(ge=0, le=1))
    blocking: bool = False


@dataclass(frozen=True)
class FaultSpec:
    """One injected fault (thesis §6.5.3, Table 17) on robot ``robot`` from ``start`` to
    ``stop`` s (inf: never restored). ``kind`` and what ``magnitude`` means:

    - ``motor_degradation``: the wheel motors keep this fraction of their drive (Table 17:
      0.1); ``wheel`` = both, left or right (one wheel makes the robot veer).
    - ``obstacle_avoidance``: the obstacle sensor keeps this fraction of its range, and the
      ``sector`` (start, width) in degrees relative to the heading goes dead.
    - ``target_lock``: the robot cannot lock onto tasks allocated to it (Table 19).
    - ``comm_unit``: the communication unit neither sends nor receives.
    - ``sensor_noise``: every Gaussian σ of its sensors is multiplied by ``magnitude``.
    """

    robot: int = field(default=0, metadata=rng(ge=0, le=4999))
    kind: Literal[
        "motor_degradation", "obstacle_avoidance", "target_lock", "comm_unit", "sensor_noise"
    ] = "motor_degradation"
    start: float = field(default=0.0, metadata=rng(ge=0, le=MAX_DURATION))
    stop: float = field(default=math.inf, metadata=rng(gt=0, le=MAX_DURATION, inf=True))
    magnitude: float = field(default=0.1, metadata=rng(ge=0, le=1000))
    wheel: Literal["both", "left", "right"] = "both"
    sector: tuple[float, float] = field(
        default=(0.0, 0.0), metadata=rng(ge=-MAX_ANGLE, le=MAX_ANGLE)
    )

    def check(self) -> list[tuple[str, str]]:
        if self.stop <= self.start:
            return [("stop", f"expected a time after start {self.start}, got {self.stop}")]
        if self.kind in ("motor_degradation", "obstacle_avoidance") and self.magnitude > 1:
            return [
                (
                    "magnitude",
                    f"expected a fraction in [0, 1] for {self.kind}, got {self.magnitude}",
                )
            ]
        return []
