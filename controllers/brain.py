"""One robot's behavior-based controller: maps, planner, behaviors, coordination, wheels.

Every control tick (thesis §5.3: detection → behavior evaluation and coordination → updates →
task allocation → movement) the simulator calls :meth:`Brain.step` with the robot's
:class:`~mjswarm.types.Perception` and inbox. The brain

1. updates its time-varying maps (§3.2.3.5) from its position, detected obstacle particles and
   detected targets: its row of the swarm's maps (:class:`controllers.maps.SwarmMaps`), which
   :mod:`controllers.swarm` updates for all robots at once (:meth:`Brain.step` alone updates
   its own row: a pass of one);
2. computes its own coverage for the planner's coverage fitness: the fraction of coverage-map
   cells (cell 2ρ·PSR) holding a position entry from the last ``maps.fitness_coverage_timeout``
   s (Table 12: 80 s; §4.2.2.7.4 "temporal coverage … from the position information belonging
   to the last 80 seconds"), and the planner observes it with the tick's fitness events
   (:mod:`controllers.swarm` computes every robot's coverage at once and updates the
   planners' fitness, rows of one :class:`controllers.planner.fitness.SwarmFitness`, in one
   pass; :meth:`Brain.step` alone, a pass of one);
3. asks the planner (if any) for a goal: ``goal_kind == "target"`` feeds target reaching,
   ``"communication"`` the communication behavior, ``hold`` stops the robot at its task; without
   a planner target reaching pursues the nearest detected target it can serve (§3.2.3.1).
   :func:`controllers.brain_pass.plan_all` plans every brain of the swarm in one pass
   (:meth:`Brain.step` alone, a pass of one): the task allocators in one pass that steps only
   those with something to do (:func:`controllers.planner.auction.step_all`), the goals'
   status as arrays over the robots with a goal;
4. runs the physical situation: its row of the swarm's stuck detector
   (:class:`controllers.behaviors.physical_situation.SwarmSituation`), which
   :mod:`controllers.swarm` advances for all robots at once once every brain has planned
   (:meth:`Brain.step` alone advances its own row: a pass of one); then the state evaluation
   (bus lines), the behaviors (each in one pass over the robots) and the coordination of
   ``controller.strategy`` to one force: the brain's rows of the swarm's
   :class:`~controllers.coordination.SwarmCoordination`, of its
   :class:`~controllers.behaviors.adaptive_wander.SwarmAdaptiveWander` and of its
   :class:`~controllers.behaviors.heuristic_wander.SwarmHeuristicWander` (the last
   behavior), run for all robots at once by :func:`controllers.coordination_pass.coordinate`
   from :mod:`controllers.swarm`, alone (a pass of one) by :meth:`Brain.step`;
5. turns the force into wheel speeds with :mod:`controllers.lowlevel` (zero while holding;
   :mod:`controllers.swarm` turns every brain's force in one pass) and passes on the
   planner's outbox, task, role and fitness terms (the planner's dict: nothing changes it),
   every brain's in one pass (:func:`~controllers.brain_pass.finish_all`).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING, Protocol

import numpy as np

from controllers.behaviors.adaptive_wander import AdaptiveWanderRow
from controllers.behaviors.base import (
    Behavior,
    PerceptionBehavior,
)
from controllers.behaviors.communication import Communication
from controllers.behaviors.environment_monitor import EnvironmentMonitor
from controllers.behaviors.heuristic_wander import HeuristicWanderRow
from controllers.behaviors.obstacle_avoidance import ObstacleAvoidance
from controllers.behaviors.physical_situation import NOT_STUCK, SituationRow
from controllers.behaviors.robot_separation import RobotSeparation
from controllers.behaviors.target_reaching import TargetReaching
from controllers.brain_pass import finish_all, plan_all
from controllers.brain_states import (
    field_parameters,
    swarm_adaptive_wander,
    swarm_coordination,
    swarm_heuristic_wander,
    swarm_maps,
    swarm_situation,
)
from controllers.coordination import CoordinationRow
from controllers.coordination_pass import coordinate, rows_of
from controllers.lowlevel import wheel_commands
from controllers.maps import RobotMaps
from mjswarm.perceptions import Perceptions
from mjswarm.types import ControlOutput, DiffDriveParams, Perception, PlannerOutput

if TYPE_CHECKING:
    from mjswarm.scenario import Scenario


class Planner(Protocol):
    """A task planner (the auction of §4.2): goals for the behaviors and messages to send.
    Each tick it first observes the robot's fitness inputs (``coverage``: the fraction of the
    region covered within the fitness coverage window, 0-1), then steps."""

    def observe(self, perception: Perception, coverage: float) -> None: ...

    def step(
        self, perception: Perception, inbox: Sequence, blocked: bool = False
    ) -> PlannerOutput: ...


_ONE = np.zeros(1, dtype=np.intp)  # the robot of a batch of one


class Brain:
    """The per-robot controller the simulator calls every control tick. ``maps``: its row of
    the swarm's maps (:func:`swarm_maps`), ``situation`` its row of the swarm's physical
    situation (:func:`swarm_situation`), ``heuristic_wander`` and ``adaptive_wander`` its rows
    of the swarm's wanders (:func:`swarm_heuristic_wander`, :func:`swarm_adaptive_wander`: the
    latter's row searches ``maps``), ``coordination`` its row of the swarm's coordination and
    state evaluation (:func:`swarm_coordination`); by default a swarm of its own each (n = 1).
    ``behaviors``: its behaviors by name, in the order of
    :data:`controllers.behaviors.state_evaluation.UNITS`. ``speed_sum`` (m/s) sums its
    measured speed over the ``speed_ticks`` ticks it was free to move (:attr:`mean_speed`)."""

    def __init__(
        self,
        robot_id: int,
        scenario: Scenario,
        drive: DiffDriveParams,
        rng: np.random.Generator,
        planner: Planner | None = None,
        maps: RobotMaps | None = None,
        situation: SituationRow | None = None,
        heuristic_wander: HeuristicWanderRow | None = None,
        adaptive_wander: AdaptiveWanderRow | None = None,
        coordination: CoordinationRow | None = None,
    ) -> None:
        self.robot_id = robot_id
        self.drive = drive
        self.planner = planner
        cfg = scenario.behaviors
        sens = scenario.sensors
        self.fields = field_parameters(scenario)
        self.maps = maps if maps is not None else swarm_maps(scenario, 1).row(0)
        rng_hw, rng_aw, rng_ps = rng.spawn(3)
        self.heuristic_wander = (
            heuristic_wander
            if heuristic_wander is not None
            else swarm_heuristic_wander(scenario, 1).row(0)
        )
        self.heuristic_wander.rng = rng_hw
        self.adaptive_wander = (
            adaptive_wander
            if adaptive_wander is not None
            else swarm_adaptive_wander(scenario, [self.maps]).row(0)
        )
        if self.adaptive_wander.maps is not self.maps:
            raise ValueError("the adaptive wander row searches other maps than the brain's")
        self.adaptive_wander.rng = rng_aw
        f = self.fields
        behaviors = [
            ObstacleAvoidance(
                f["obstacle_repulsive"],
                f["obstacle_tangential"],
                cfg.tangent_boundary_points,
                cfg.tangent_boundary_gap,
                sens.obstacle_rays,
            ),
            EnvironmentMonitor(f["environment_monitor"], scenario.world.banned),
            RobotSeparation(f["robot_separation"], sens.rsdsr),
            TargetReaching(f["target_reaching"]),
            Communication(f["communication"]),
            self.adaptive_wander,
            self.heuristic_wander,
        ]
        self.behaviors: dict[str, Behavior] = {b.name: b for b in behaviors}
        self.coordination = (
            coordination if coordination is not None else swarm_coordination(scenario, 1).row(0)
        )
        self.situation = (
            situation if situation is not None else swarm_situation(scenario, drive, 1).row(0)
        )
        self.situation.rng = rng_ps
        self.speed_sum = 0.0
        self.speed_ticks = 0

    @property
    def mean_speed(self) -> float:
        """E{v_r} in m/s: mean measured speed over the ticks it was free to move (the maximum
        speed before any), at least 20 % of the maximum."""
        v = self.speed_sum / self.speed_ticks if self.speed_ticks else self.drive.max_speed
        return max(v, 0.2 * self.drive.max_speed)

    def coverage(self) -> float:
        """The robot's coverage over the last fitness window (fraction of all cells, 0-1), as
        of the last map update."""
        return self.maps.fitness_coverage.fraction_occupied()

    def memory(self) -> dict[str, tuple[int, int]]:
        """The robot's map memory now: name → (entries, bytes) (live entries × 32 B)."""
        return self.maps.memory()

    def perception_behaviors(self) -> list[PerceptionBehavior]:
        """The behaviors whose responses :mod:`controllers.swarm` may compute for all robots
        together (functions of the tick's perception only)."""
        return [b for b in self.behaviors.values() if isinstance(b, PerceptionBehavior)]

    def step(self, perception: Perception, inbox: Sequence) -> ControlOutput:
        """One control tick: perception and messages in, wheel command and messages out. The
        robot's maps, fitness, planner, physical situation, behaviors, coordination and
        wander rows are stepped here, alone (a pass of one each)."""
        self.maps.update(perception)
        coverage = self.coverage()
        if self.planner is not None:
            self.planner.observe(perception, coverage)
        blocked = self.situation.stuck != NOT_STUCK
        one = Perceptions.of([perception])  # a batch of one
        (planned,) = plan_all([self], one, [inbox], [coverage], [blocked])
        self.situation.update(perception, planned.exempt, planned.reaching)
        c = coordinate([self], [planned], one, rows_of([self]))
        wheels = np.zeros((1, 2))
        if not planned.hold:
            wheels = wheel_commands(c.force, one, _ONE, self.drive)
        return finish_all([self], [planned], c.force, [c.records], [0], c.stuck, one, wheels)[0]
