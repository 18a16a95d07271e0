"""Scenarios: TOML files parsed into frozen dataclasses and validated at load.

Defaults are the thesis's values (Table 11 for the embedded default scenario). Every error
names the file and the dotted key (see ``config_schema``). Dotted overrides
(``run.duration=60``) are applied to the raw table before validation, so they are checked
exactly like file content; an error an override caused names ``--set``. Every number has a
finite physical range (``scenario_limits``).
"""

from __future__ import annotations

import copy
import dataclasses
import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

from mjswarm.config_schema import ScenarioError, build, rng
from mjswarm.scenario_files import DEFAULT_SOURCE, read_scenario_table, toml_problem
from mjswarm.scenario_limits import (
    MAX_ANGLE,
    MAX_DEPTH,
    MAX_DURATION,
    MAX_ELEVATION,
    MAX_MAGNITUDE,
    MAX_OBSTACLE_HEIGHT,
    MAX_RANGE,
    MAX_SEED,
    MAX_SENSOR_TYPE,
    MAX_SPEED,
    MAX_TASKS,
    MAX_WORLD_SIZE,
    MIN_RANGE,
    MIN_RESOLUTION,
    MIN_WORLD_SIZE,
    check_limits,
)

__all__ = ["Scenario", "ScenarioError", "load_scenario", "default_scenario", "parse_override"]


@dataclass(frozen=True)
class RunConfig:
    """``duration`` s; ``control_hz`` control ticks per s (thesis: 10 Hz); ``physics_dt`` s;
    ``stop_on_tip``: end the run (status "tipped") as soon as a robot tips over
    (``mjswarm.tipping``) instead of reporting it and going on."""

    duration: float = field(default=3600.0, metadata=rng(gt=0, le=MAX_DURATION))
    seed: int = field(default=0, metadata=rng(ge=0, le=MAX_SEED))
    control_hz: float = field(default=10.0, metadata=rng(ge=0.1, le=1000))
    physics_dt: float = field(default=0.02, metadata=rng(ge=1e-4, le=0.1))
    dynamics: Literal["mujoco", "kinematic"] = "mujoco"
    stop_on_tip: bool = False

    def check(self) -> list[tuple[str, str]]:
        period = 1.0 / self.control_hz
        if self.physics_dt > period + 1e-12:
            return [
                (
                    "physics_dt",
                    f"expected at most the control period {period:g} s, got {self.physics_dt:g}",
                )
            ]
        ratio = period / self.physics_dt
        if ratio > 1000.5:
            return [
                (
                    "physics_dt",
                    f"expected at most 1000 physics steps per control period {period:g} s, "
                    f"got {self.physics_dt:g} s steps",
                )
            ]
        if abs(ratio - round(ratio)) > 1e-6:
            return [
                (
                    "physics_dt",
                    f"expected a divisor of the control period {period:g} s, got {self.physics_dt:g}",
                )
            ]
        return []

    @property
    def substeps(self) -> int:
        """Physics steps per control tick."""
        return max(1, round(1.0 / (self.control_hz * self.physics_dt)))


MESH_COORDINATE = 1e8  # m: the largest mesh coordinate a placement key may name


@dataclass(frozen=True)
class TerrainConfig:
    """Terrain: ``flat``, seeded smooth ``hills``, or a user ``mesh`` (OBJ/STL/PLY/GLB/DAE).

    ``kind`` defaults to ``mesh`` when a ``mesh`` path is given, else ``flat``. ``resolution`` is
    the hfield cell size in m. ``mesh`` is resolved relative to the scenario file. ``height`` is
    the hills' peak height in m, ``hills`` their count, ``seed`` their seed (None: derived from
    ``run.seed``).

    Mesh placement (``mjswarm.world.mesh_placement``), in this order: ``crop`` (x0, y0, x1, y1)
    keeps the part of the mesh over that rectangle (mesh units); ``scale`` multiplies x, y and z;
    ``fit = "region"`` instead scales x, y and z by one factor and translates x, y so the mesh's
    (cropped) x/y extent covers the region, centred; ``z_scale`` multiplies heights (vertical
    exaggeration); ``offset`` (dx, dy, dz) m is added last.
    """

    kind: Literal["flat", "hills", "mesh"] | None = None
    mesh: str | None = None
    resolution: float = field(default=1.0, metadata=rng(ge=MIN_RESOLUTION, le=MAX_WORLD_SIZE))
    height: float = field(default=4.0, metadata=rng(ge=0, le=MAX_ELEVATION))
    hills: int = field(default=6, metadata=rng(ge=0, le=1000))
    hill_radius: float = field(default=15.0, metadata=rng(gt=0, le=MAX_WORLD_SIZE))
    seed: int | None = field(default=None, metadata=rng(ge=0, le=MAX_SEED))
    fit: Literal["none", "region"] = "none"
    # mesh coordinates may be UTM-like (easting/northing in the millions of metres)
    offset: tuple[float, float, float] = field(
        default=(0.0, 0.0, 0.0), metadata=rng(ge=-MESH_COORDINATE, le=MESH_COORDINATE)
    )
    scale: float = field(default=1.0, metadata=rng(gt=0, le=MAX_MAGNITUDE))
    z_scale: float = field(default=1.0, metadata=rng(gt=0, le=MAX_MAGNITUDE))
    crop: tuple[float, float, float, float] | None = field(
        default=None, metadata=rng(ge=-MESH_COORDINATE, le=MESH_COORDINATE)
    )

    def __post_init__(self) -> None:
        if self.kind is None:  # implied by whether a mesh is given
            object.__setattr__(self, "kind", "mesh" if self.mesh else "flat")

    def check(self) -> list[tuple[str, str]]:
        if self.kind == "mesh" and not self.mesh:
            return [("mesh", "expected a mesh file path when kind = 'mesh'")]
        if self.mesh and self.kind != "mesh":
            return [("kind", "expected 'mesh' (or no kind) when a mesh file is given")]
        if self.fit == "region" and self.scale != 1.0:
            return [("scale", "expected no scale with fit = 'region' (the fit sets the scale)")]
        if self.crop is not None and not (
            self.crop[2] > self.crop[0] and self.crop[3] > self.crop[1]
        ):
            return [
                ("crop", f"expected (x0, y0, x1, y1) with x1 > x0 and y1 > y0, got {self.crop}")
            ]
        return []


@dataclass(frozen=True)
class ObstacleSpec:
    """One placed obstacle. ``shape``: a primitive (``box``, ``cylinder``) or a thesis test
    shape (Figs 47-50). ``position`` (x, y) m; ``size`` (length, width) m of the footprint
    (for a cylinder: (diameter, diameter)); ``height`` m; ``yaw`` degrees."""

    shape: Literal[
        "box", "cylinder", "rectangular", "partially_concave", "concave", "strongly_concave"
    ] = "box"
    position: tuple[float, float] = field(default=(0.0, 0.0), metadata=rng(ge=0, le=MAX_WORLD_SIZE))
    size: tuple[float, float] = field(default=(2.0, 2.0), metadata=rng(gt=0, le=MAX_WORLD_SIZE))
    height: float = field(default=1.0, metadata=rng(gt=0, le=MAX_OBSTACLE_HEIGHT))
    yaw: float = field(default=0.0, metadata=rng(ge=-MAX_ANGLE, le=MAX_ANGLE))


@dataclass(frozen=True)
class ObstaclesConfig:
    """``density`` is the fraction of the region's area covered by generated obstacles
    (thesis §6.5.1.2: 0.105). Generated obstacles are boxes/cylinders with footprint sides
    in [``min_size``, ``max_size``] m, kept ``clearance`` m away from robot start positions.
    ``walls`` adds boundary walls of ``wall_height`` m."""

    density: float = field(default=0.0, metadata=rng(ge=0, lt=0.6))
    seed: int | None = field(default=None, metadata=rng(ge=0, le=MAX_SEED))
    min_size: float = field(default=1.0, metadata=rng(ge=0.05, le=MAX_WORLD_SIZE))
    max_size: float = field(default=5.0, metadata=rng(ge=0.05, le=MAX_WORLD_SIZE))
    height: float = field(default=1.5, metadata=rng(gt=0, le=MAX_OBSTACLE_HEIGHT))
    clearance: float = field(default=4.0, metadata=rng(ge=0, le=MAX_WORLD_SIZE))
    walls: bool = True
    wall_height: float = field(default=1.5, metadata=rng(gt=0, le=MAX_OBSTACLE_HEIGHT))
    items: tuple[ObstacleSpec, ...] = ()

    def check(self) -> list[tuple[str, str]]:
        if self.min_size > self.max_size:
            return [("min_size", f"expected at most max_size {self.max_size}, got {self.min_size}")]
        return []


@dataclass(frozen=True)
class BannedRegion:
    """An axis-aligned region (x0, y0, x1, y1) in m, banned from ``start`` to ``stop`` s
    (thesis §3.2.2.7: banned only during configured time windows)."""

    rect: tuple[float, float, float, float] = field(
        default=(0.0, 0.0, 1.0, 1.0), metadata=rng(ge=-MAX_RANGE, le=MAX_RANGE)
    )
    start: float = field(default=0.0, metadata=rng(ge=0, le=MAX_DURATION))
    stop: float = field(default=math.inf, metadata=rng(gt=0, le=MAX_DURATION, inf=True))

    def check(self) -> list[tuple[str, str]]:
        x0, y0, x1, y1 = self.rect
        if x1 <= x0 or y1 <= y0:
            return [("rect", "expected (x0, y0, x1, y1) with x1 > x0 and y1 > y0")]
        if self.stop <= self.start:
            return [("stop", f"expected a time after start {self.start}, got {self.stop}")]
        return []


@dataclass(frozen=True)
class WorldConfig:
    """The region is the square [0, ``size``] × [0, ``size``] m (thesis: 100 × 100 m)."""

    size: float = field(default=100.0, metadata=rng(ge=MIN_WORLD_SIZE, le=MAX_WORLD_SIZE))
    terrain: TerrainConfig = TerrainConfig()
    obstacles: ObstaclesConfig = ObstaclesConfig()
    banned: tuple[BannedRegion, ...] = ()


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


BehaviorName = Literal[
    "target_reaching",
    "obstacle_avoidance",
    "robot_separation",
    "heuristic_wander",
    "adaptive_wander",
    "communication",
    "environment_monitor",
]
FieldName = Literal[
    "target_reaching",
    "obstacle_repulsive",
    "obstacle_tangential",
    "robot_separation",
    "heuristic_wander",
    "adaptive_wander",
    "communication",
    "environment_monitor",
]


@dataclass(frozen=True)
class FieldOverride:
    """Override of one behavior's eq. (1) parameters (thesis Table 1); unset values keep Table 1.
    Forces are unitless field magnitudes, distances in m."""

    behavior: FieldName = "target_reaching"
    f1: float | None = field(default=None, metadata=rng(ge=0, le=MAX_MAGNITUDE))
    f2: float | None = field(default=None, metadata=rng(ge=0, le=MAX_MAGNITUDE))
    f3: float | None = field(default=None, metadata=rng(ge=0, le=MAX_MAGNITUDE))
    x1: float | None = field(default=None, metadata=rng(gt=0, le=MAX_RANGE))
    x2: float | None = field(default=None, metadata=rng(gt=0, le=MAX_RANGE))
    x3: float | None = field(default=None, metadata=rng(gt=0, le=MAX_RANGE))


@dataclass(frozen=True)
class BehaviorsConfig:
    """Behavior parameters the thesis leaves open (§3.2.3; choices in docs/thesis-notes.md).

    ``disabled`` behaviors are always inhibited (e.g. ``["adaptive_wander"]`` for the
    heuristic-wander-only runs of Table 8). ``fields`` override Table 1.
    Heuristic wander (§3.2.3.4): ``wander_theta_max``/``wander_theta_res`` degrees, a new
    direction every ``wander_dwell_time`` s.
    Adaptive wander (§3.2.3.5.2): expanding-ring search from depth ``adaptive_min_depth`` to
    ``adaptive_max_depth`` (cells) until ``adaptive_enough_cells`` free cells are found; angle
    check ``adaptive_angle_threshold`` degrees (α_w_thr); obstacle-crash check row density
    threshold ``adaptive_row_density`` (Fig 30); a wander point counts as reached within
    ``adaptive_arrive_distance`` m; ``adaptive_use_target_map`` also skips cells with recent
    targets. Tangential force (§3.2.3.2): up to ``tangent_boundary_points`` boundary points,
    chained at most ``tangent_boundary_gap`` m apart. Physical situation (§3.2.4): stuck when the
    robot moved less than ``stuck_distance`` m in ``stuck_window`` s (physically stuck when its
    wheels meanwhile turned faster than ``stuck_slip_speed`` m/s at the rim); then noise uniform
    in ±``stuck_noise`` is added for ``stuck_escape_time`` s (always, if ``noise_always``).
    A goal minimum (§3.2.2.9 "local minima detection", our progress check): the best distance to
    a goal whose field reaches the robot has not shrunk by ``stuck_progress_distance`` m for
    ``stuck_progress_window`` s (0: off); then target reaching and communication are inhibited
    for ``stuck_progress_escape_time`` s and the robot wanders.
    Coordination choices (§3.2.1.1): ``evaluator1_goal_exception`` lets target reaching or
    communication act beside obstacle avoidance while nothing lies between the robot and the
    goal: it is nearer than the nearest obstacle, or no obstacle particle is within
    ``evaluator1_goal_clearance`` m of the straight path to it (0: only the first test) (False:
    Evaluator 1 always inhibits them, the literal text); ``evaluator3_goal_inhibits`` keeps
    heuristic wander off while a goal is pursued.
    """

    disabled: tuple[BehaviorName, ...] = ()
    fields: tuple[FieldOverride, ...] = ()
    wander_theta_max: float = field(default=60.0, metadata=rng(ge=0, le=180))
    wander_theta_res: float = field(default=5.0, metadata=rng(gt=0, le=180))
    wander_dwell_time: float = field(default=4.0, metadata=rng(gt=0, le=MAX_DURATION))
    adaptive_min_depth: int = field(default=1, metadata=rng(ge=1, le=1000))
    adaptive_max_depth: int = field(default=8, metadata=rng(ge=1, le=1000))
    adaptive_enough_cells: int = field(default=3, metadata=rng(ge=1, le=1_000_000))
    adaptive_angle_threshold: float = field(default=90.0, metadata=rng(gt=0, le=180))
    adaptive_row_density: float = field(default=0.5, metadata=rng(ge=0, le=1))
    adaptive_arrive_distance: float = field(default=3.0, metadata=rng(gt=0, le=MAX_WORLD_SIZE))
    adaptive_use_target_map: bool = False
    tangent_boundary_points: int = field(default=7, metadata=rng(ge=2, le=1024))
    tangent_boundary_gap: float = field(default=1.0, metadata=rng(gt=0, le=MAX_WORLD_SIZE))
    stuck_window: float = field(default=5.0, metadata=rng(gt=0, le=MAX_DURATION))
    stuck_distance: float = field(default=0.5, metadata=rng(ge=0, le=MAX_WORLD_SIZE))
    stuck_slip_speed: float = field(default=0.5, metadata=rng(ge=0, le=MAX_SPEED))
    stuck_escape_time: float = field(default=3.0, metadata=rng(ge=0, le=MAX_DURATION))
    stuck_noise: tuple[float, float, float] = field(
        default=(10.0, 10.0, 10.0), metadata=rng(ge=0, le=MAX_MAGNITUDE)
    )
    noise_always: bool = False
    stuck_progress_window: float = field(default=10.0, metadata=rng(ge=0, le=MAX_DURATION))
    stuck_progress_distance: float = field(default=1.0, metadata=rng(gt=0, le=MAX_WORLD_SIZE))
    stuck_progress_escape_time: float = field(default=20.0, metadata=rng(ge=0, le=MAX_DURATION))
    evaluator1_goal_exception: bool = True
    evaluator1_goal_clearance: float = field(default=1.0, metadata=rng(ge=0, le=MAX_WORLD_SIZE))
    evaluator3_goal_inhibits: bool = True

    def check(self) -> list[tuple[str, str]]:
        if self.adaptive_max_depth < self.adaptive_min_depth:
            low = self.adaptive_min_depth
            got = self.adaptive_max_depth
            return [("adaptive_max_depth", f"expected at least {low}, got {got}")]
        if self.wander_theta_res > self.wander_theta_max > 0:
            high = self.wander_theta_max
            return [("wander_theta_res", f"expected at most {high}, got {self.wander_theta_res}")]
        return []


@dataclass(frozen=True)
class MapsConfig:
    """Time-varying maps of adaptive wander (§3.2.3.5). ``coverage_timeout`` TO_cov s (Table 11:
    400; Table 9 used 200); ``obstacle_timeout`` TO_obs s (None: 1.5·TO_cov) and
    ``target_timeout`` TO_tar s (None: TO_cov/4); cells are 2ρ·PSR (coverage, target) and 2ρ·ODSR
    (obstacle) with ``rho`` ρ = 0.8. Maps take new entries every ``update_period`` s.
    ``fitness_coverage_timeout`` s is the window of the coverage the planner's fitness uses
    (Table 12: 80)."""

    coverage_timeout: float = field(default=400.0, metadata=rng(gt=0, le=MAX_DURATION))
    obstacle_timeout: float | None = field(default=None, metadata=rng(gt=0, le=MAX_DURATION))
    target_timeout: float | None = field(default=None, metadata=rng(gt=0, le=MAX_DURATION))
    rho: float = field(default=0.8, metadata=rng(gt=0, le=1))
    update_period: float = field(default=0.5, metadata=rng(gt=0, le=MAX_DURATION))
    fitness_coverage_timeout: float = field(default=80.0, metadata=rng(gt=0, le=MAX_DURATION))

    @property
    def to_obs(self) -> float:
        """TO_obs in s: the configured value or 1.5·TO_cov (§3.2.3.5)."""
        given = self.obstacle_timeout
        return given if given is not None else 1.5 * self.coverage_timeout

    @property
    def to_tar(self) -> float:
        """TO_tar in s: the configured value or TO_cov/4 (§3.2.3.5)."""
        given = self.target_timeout
        return given if given is not None else self.coverage_timeout / 4.0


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


@dataclass(frozen=True)
class Scenario:
    """A whole scenario. ``source`` is the file it came from (for messages and relative paths)."""

    name: str = "scenario"
    description: str = ""
    run: RunConfig = RunConfig()
    world: WorldConfig = WorldConfig()
    swarm: SwarmConfig = SwarmConfig()
    sensors: SensorsConfig = SensorsConfig()
    controller: ControllerConfig = ControllerConfig()
    comms: CommsConfig = CommsConfig()
    tasks: TasksConfig = TasksConfig()
    allocation: AllocationConfig = AllocationConfig()
    behaviors: BehaviorsConfig = BehaviorsConfig()
    maps: MapsConfig = MapsConfig()
    faults: tuple[FaultSpec, ...] = ()
    source: str = "<default>"

    def check(self) -> list[tuple[str, str]]:
        limits = check_limits(self)
        if limits:
            return limits
        for i, f in enumerate(self.faults):
            if f.robot >= self.swarm.count:
                return [
                    (
                        f"faults[{i}].robot",
                        f"expected a robot id below swarm.count = {self.swarm.count}, got {f.robot}",
                    )
                ]
        return []


def parse_override(text: str) -> tuple[str, Any]:
    """Parse ``KEY=VALUE``; VALUE is TOML (``3``, ``2.5``, ``true``, ``[1, 2]``, ``"s"``) or a bare
    string."""
    if "=" not in text:
        raise ScenarioError("--set", text, "expected KEY=VALUE")
    key, raw = text.split("=", 1)
    key = key.strip()
    if not key or any(not part for part in key.split(".")):
        raise ScenarioError("--set", text, "expected a dotted key such as run.duration")
    try:
        value = tomllib.loads(f"v = {raw}")["v"]
    except tomllib.TOMLDecodeError:
        value = raw.strip()
    except (ValueError, RecursionError, MemoryError) as err:  # too many digits, too deep
        raise ScenarioError("--set", key, f"cannot read the value: {toml_problem(err)}") from None
    return key, value


def _check_depth(data: Any, source: str) -> None:
    """Tables and lists nested at most MAX_DEPTH levels (deeper input is no scenario, and
    would exhaust Python's recursion in copying and checking it)."""
    stack = [(data, "", 0)]
    while stack:
        node, key, depth = stack.pop()
        if depth > MAX_DEPTH:
            shown = key if len(key) <= 60 else key[:57] + "..."
            raise ScenarioError(
                source, shown, f"expected tables and lists nested at most {MAX_DEPTH} levels"
            )
        if isinstance(node, dict):
            stack.extend((v, f"{key}.{k}" if key else str(k), depth + 1) for k, v in node.items())
        elif isinstance(node, list):
            stack.extend((v, f"{key}[{i}]", depth + 1) for i, v in enumerate(node))


def blame_overrides(
    err: ScenarioError, source: str, overrides: list[str] | tuple[str, ...]
) -> ScenarioError:
    """``err`` (about the scenario from ``source``) as an error of ``--set`` when an override
    caused it: its key is, lies under or above an overridden key, or the scenario is the
    embedded default (valid by itself, so only an override can make it fail)."""
    if err.source != source or not overrides:
        return err
    keys = []
    for text in overrides:
        try:
            keys.append(parse_override(text)[0])
        except ScenarioError:
            continue
    if source.startswith(DEFAULT_SOURCE) or any(_related(err.key, k) for k in keys):
        return ScenarioError("--set", err.key, err.message)
    return err


def _related(a: str, b: str) -> bool:
    """Whether dotted keys ``a`` and ``b`` are the same or one lies under the other."""
    if a == b:
        return True
    short, long = sorted((a, b), key=len)
    return bool(short) and long.startswith(short) and long[len(short)] in ".["


def _apply_override(data: dict[str, Any], key: str, value: Any) -> None:
    node = data
    parts = key.split(".")
    for part in parts[:-1]:
        nxt = node.setdefault(part, {})
        if not isinstance(nxt, dict):
            raise ScenarioError("--set", key, f"{part} is not a table")
        node = nxt
    node[parts[-1]] = value


def scenario_from_dict(
    data: dict[str, Any],
    source: str,
    base_dir: Path | None = None,
    overrides: list[str] | tuple[str, ...] = (),
) -> Scenario:
    """Validate a raw table (plus ``KEY=VALUE`` overrides) into a Scenario."""
    _check_depth(data, source)
    data = copy.deepcopy(data)
    data.pop("source", None)
    for text in overrides:
        key, value = parse_override(text)
        _check_depth(value, "--set")
        _apply_override(data, key, value)
    try:
        scenario = build(Scenario, data, "", source)
        terrain = scenario.world.terrain
        if terrain.mesh:
            try:
                path = Path(terrain.mesh).expanduser()
                if not path.is_absolute():
                    path = (base_dir or Path.cwd()) / path
                found = path.is_file()
            except (OSError, RuntimeError) as err:  # a name too long, an unknown ~user
                raise ScenarioError(source, "world.terrain.mesh", f"bad path: {err}") from None
            if not found:
                raise ScenarioError(
                    source,
                    "world.terrain.mesh",
                    f"expected an existing mesh file, got {str(path)!r}",
                )
            terrain = dataclasses.replace(terrain, mesh=str(path.resolve()))
            scenario = dataclasses.replace(
                scenario, world=dataclasses.replace(scenario.world, terrain=terrain)
            )
    except ScenarioError as err:
        raise blame_overrides(err, source, overrides) from None
    return dataclasses.replace(scenario, source=source)


def load_scenario(
    path: str | Path | None = None, overrides: list[str] | tuple[str, ...] = ()
) -> Scenario:
    """Load a scenario file (the embedded default when ``path`` is None), its ``extends``
    chain resolved (mjswarm.scenario_files)."""
    data, source, base = read_scenario_table(path)
    return scenario_from_dict(data, source, base, overrides)


def default_scenario(overrides: list[str] | tuple[str, ...] = ()) -> Scenario:
    """The embedded default scenario (thesis Table 11)."""
    return load_scenario(None, overrides)
