"""What a scenario's brains share, built from the scenario: the Table 1 field parameters and
the swarm-wide states, one row per brain — the time-varying maps (§3.2.3.5), the physical
situation (§3.2.2.9), heuristic wander (§3.2.3.4), adaptive wander (§3.2.3.5.2) and the
coordination with the state evaluation (§3.2.1.1, §3.2.2.8).

Each :class:`controllers.brain.Brain` reads its rows (a brain built alone has a swarm of one
of each); :mod:`controllers.registration` builds one of each for the whole swarm.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import TYPE_CHECKING

from controllers.behaviors.adaptive_wander import SwarmAdaptiveWander
from controllers.behaviors.heuristic_wander import SwarmHeuristicWander
from controllers.behaviors.physical_situation import SwarmSituation
from controllers.coordination import SwarmCoordination
from controllers.fields import FieldParams, table1, with_overrides
from controllers.maps import RobotMaps, SwarmMaps
from mjswarm.types import DiffDriveParams

if TYPE_CHECKING:
    from mjswarm.scenario import Scenario


def communication_range(scenario: Scenario) -> float:
    """CR for Table 1 in m: ``comms.range``, or the region diagonal when it is 0 (unbounded)."""
    cr = scenario.comms.range
    return cr if cr > 0 else math.sqrt(2.0) * scenario.world.size


def swarm_maps(scenario: Scenario, robots: int) -> SwarmMaps:
    """The time-varying maps (§3.2.3.5) of ``robots`` brains of ``scenario``, one row each."""
    s = scenario.sensors
    return SwarmMaps(scenario.world.size, s.psr, s.odsr, scenario.maps, robots)


def swarm_situation(scenario: Scenario, drive: DiffDriveParams, robots: int) -> SwarmSituation:
    """The physical situation (§3.2.2.9) of ``robots`` brains of ``scenario`` on ``drive``,
    one row each; each brain gives its row its noise generator."""
    cfg = scenario.behaviors
    return SwarmSituation(
        robots,
        cfg.stuck_window,
        cfg.stuck_distance,
        cfg.stuck_slip_speed,
        cfg.stuck_escape_time,
        cfg.stuck_noise,
        drive.wheel_radius,
        cfg.noise_always,
        cfg.stuck_progress_window,
        cfg.stuck_progress_distance,
        cfg.stuck_progress_escape_time,
    )


def swarm_heuristic_wander(scenario: Scenario, robots: int) -> SwarmHeuristicWander:
    """Heuristic wander (§3.2.3.4) of ``robots`` brains of ``scenario``, one row each; each
    brain gives its row its generator."""
    cfg = scenario.behaviors
    return SwarmHeuristicWander(
        field_parameters(scenario)["heuristic_wander"],
        robots,
        math.radians(cfg.wander_theta_max),
        math.radians(cfg.wander_theta_res),
        cfg.wander_dwell_time,
    )


def swarm_adaptive_wander(scenario: Scenario, maps: Sequence[RobotMaps]) -> SwarmAdaptiveWander:
    """Adaptive wander (§3.2.3.5.2) of the brains of ``scenario`` whose maps are ``maps`` (row
    r searches ``maps[r]``), one row each; each brain gives its row its generator."""
    return SwarmAdaptiveWander(
        field_parameters(scenario)["adaptive_wander"],
        maps,
        scenario.behaviors,
        retry=scenario.maps.update_period,
    )


def swarm_coordination(scenario: Scenario, robots: int) -> SwarmCoordination:
    """The coordination (§3.2.1.1) and state evaluation (§3.2.2.8) of ``robots`` brains of
    ``scenario`` under ``controller.strategy``, one row each."""
    cfg = scenario.behaviors
    return SwarmCoordination(
        robots,
        scenario.controller.strategy,
        cfg.disabled,
        goal_exception=cfg.evaluator1_goal_exception,
        goal_inhibits_heuristic=cfg.evaluator3_goal_inhibits,
        goal_clearance=cfg.evaluator1_goal_clearance,
    )


def field_parameters(scenario: Scenario) -> dict[str, FieldParams]:
    """Table 1 for the scenario's sensor ranges, with its ``behaviors.fields`` overrides."""
    s = scenario.sensors
    return with_overrides(
        table1(s.psr, s.odsr, s.rsdsr, communication_range(scenario)), scenario.behaviors.fields
    )
