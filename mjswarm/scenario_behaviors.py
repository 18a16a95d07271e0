"""The scenario's brain sections: the behaviors' parameters (``[behaviors]``, thesis §3.2.3,
Table 1 field overrides) and the adaptive-wander maps (``[maps]``, §3.2.3.5).

Lengths in m, angles in degrees, times in s, forces unitless field magnitudes; each number's
range is in ``mjswarm.scenario_limits``. ``mjswarm.scenario`` assembles the sections into a
Scenario.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

from mjswarm.config_schema import rng
from mjswarm.scenario_limits import (
    MAX_DURATION,
    MAX_MAGNITUDE,
    MAX_RANGE,
    MAX_SPEED,
    MAX_WORLD_SIZE,
)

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
