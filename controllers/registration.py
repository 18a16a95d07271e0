"""The project's controllers as the simulator's registry knows them (``mjswarm.controller_registry``).

pyproject.toml's ``[project.entry-points."mjswarm.controllers"]`` names the two factories here:

- ``behavior``: the thesis's brain (:class:`controllers.brain.Brain`) on every robot, each with
  its task allocator (auction + fitness, §4.2) on an unsynchronised clock and its rows of the
  swarm's maps (§3.2.3.5), physical situation (§3.2.2.9), heuristic wander (§3.2.3.4) and
  adaptive wander (§3.2.3.5.2); the allocators' state reaches the run's metrics through
  :class:`PlannerObserver`;
- ``waypoint``: :class:`controllers.waypoint.WaypointController` through the scenario's
  ``controller.waypoints`` (no task allocation, no observer);
- ``wander``: the same controller through random waypoints across the region, one list per
  robot (``mjswarm bench``'s light load: every robot keeps driving, and bumping, all run).

Either runs the caller's own per-robot controllers instead when the setup brings a
``robot_factory`` (scripted robots; no planners then, so no observer). All robots are stepped
together by :class:`controllers.swarm.Swarm`.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from controllers.brain import Brain
from controllers.brain_states import (
    swarm_adaptive_wander,
    swarm_coordination,
    swarm_heuristic_wander,
    swarm_maps,
    swarm_situation,
)
from controllers.planner.auction import TaskAllocator, draw_clock_offsets, swarm_fitness
from controllers.planner.fitness import SwarmFitness
from controllers.swarm import Swarm
from controllers.waypoint import WaypointController
from mjswarm.controller_registry import Controller, SwarmSetup
from mjswarm.messages import Message
from mjswarm.types import ControlOutput, Perception

__all__ = ["ControlledSwarm", "PlannerObserver", "behavior", "waypoint", "wander"]

WANDER_WAYPOINTS = 20  # random waypoints per robot (``wander``)
WANDER_MARGIN = 5.0  # m: they keep this far from the region's edges
WANDER_TOLERANCE = 1.0  # m: a waypoint counts as reached this close


class PlannerObserver:
    """The allocation metrics of a swarm's task allocators (``mjswarm.controller_registry.
    AllocationObserver``): counts from their ``stats``, the fitness sum from their ``fitness``
    rows."""

    def __init__(self, planners: Sequence[TaskAllocator]) -> None:
        self.planners = planners
        # the planners by the swarm fitness holding their rows: (state, planners, rows)
        by_state: dict[int, tuple[SwarmFitness, list[int], list[int]]] = {}
        for j, p in enumerate(planners):
            state = p.fitness.swarm
            _, members, rows = by_state.setdefault(id(state), (state, [], []))
            members.append(j)
            rows.append(p.fitness.robot)
        self._fitness = [
            (state, np.array(members, dtype=np.intp), np.array(rows, dtype=np.intp))
            for state, members, rows in by_state.values()
        ]

    def allocation_counts(self) -> tuple[np.ndarray, np.ndarray]:
        """Tasks allocated (acknowledged as worker) and tasks managed so far, (n,) int each."""
        allocated = np.array([p.stats["allocated"] for p in self.planners], dtype=int)
        managed = np.array([p.stats["managed"] for p in self.planners], dtype=int)
        return allocated, managed

    def fitness_sums(self) -> np.ndarray:
        """F_success − F_failure per robot, (n,) float; NaN before its planner's first step."""
        out = np.empty(len(self.planners))
        for state, members, rows in self._fitness:
            out[members] = state.nets(rows)
        return out


class ControlledSwarm:
    """Per-robot ``controllers`` stepped together each tick; ``planners`` are the brains' task
    allocators (empty without), ``observer`` their metrics (None without planners)."""

    def __init__(
        self, controllers: list[Controller], planners: Sequence[TaskAllocator] = ()
    ) -> None:
        self.controllers = controllers
        self.planners = list(planners)
        self.observer = PlannerObserver(self.planners) if self.planners else None
        self._swarm = Swarm()

    def step(
        self, perceptions: Sequence[Perception], inboxes: Sequence[Sequence[Message]]
    ) -> Sequence[ControlOutput]:
        """One control tick of every robot, outputs in robot order (columns for a swarm of
        brains, :class:`~mjswarm.types.SwarmOutputs`)."""
        return self._swarm.step(self.controllers, perceptions, inboxes)


def _scripted(setup: SwarmSetup) -> ControlledSwarm:
    """The setup's own per-robot controllers, each with its robot's ``brains`` stream."""
    sc, factory = setup.scenario, setup.robot_factory
    rngs = setup.streams.per_robot("brains", setup.n)
    return ControlledSwarm([factory(i, sc, setup.drive, rngs[i]) for i in range(setup.n)])


def _planners(setup: SwarmSetup) -> list[TaskAllocator]:
    """One task allocator (auction + fitness, §4.2) per robot, with unsynchronised clocks, and
    their fitness rows of one swarm-wide state (§4.2.2.7)."""
    sc = setup.scenario
    offsets = draw_clock_offsets(sc.allocation, setup.n, setup.streams.generator("clocks"))
    rngs = setup.streams.per_robot("planners", setup.n)
    fitness = swarm_fitness(sc.allocation, setup.n)
    return [
        TaskAllocator(
            i,
            primary,
            sc.allocation,
            rngs[i],
            float(offsets[i]),
            communication_range=sc.comms.range,
            fitness=fitness.row(i),
        )
        for i, primary in enumerate(setup.primary_types)
    ]


def behavior(setup: SwarmSetup) -> ControlledSwarm:
    """``controller.name = "behavior"``: a Brain with its task allocator on every robot."""
    if setup.robot_factory is not None:
        return _scripted(setup)
    planners = _planners(setup)
    rngs = setup.streams.per_robot("brains", setup.n)
    maps = swarm_maps(setup.scenario, setup.n)  # one row per robot (§3.2.3.5)
    map_rows = [maps.row(i) for i in range(setup.n)]
    situation = swarm_situation(setup.scenario, setup.drive, setup.n)  # (§3.2.2.9)
    wander = swarm_heuristic_wander(setup.scenario, setup.n)  # (§3.2.3.4)
    adaptive = swarm_adaptive_wander(setup.scenario, map_rows)  # (§3.2.3.5.2)
    coordination = swarm_coordination(setup.scenario, setup.n)  # (§3.2.1.1, §3.2.2.8)
    brains: list[Controller] = [
        Brain(
            i,
            setup.scenario,
            setup.drive,
            rngs[i],
            planner=planners[i],
            maps=map_rows[i],
            situation=situation.row(i),
            heuristic_wander=wander.row(i),
            adaptive_wander=adaptive.row(i),
            coordination=coordination.row(i),
        )
        for i in range(setup.n)
    ]
    return ControlledSwarm(brains, planners)


def waypoint(setup: SwarmSetup) -> ControlledSwarm:
    """``controller.name = "waypoint"``: every robot drives through ``controller.waypoints``."""
    if setup.robot_factory is not None:
        return _scripted(setup)
    cfg = setup.scenario.controller
    return ControlledSwarm(
        [
            WaypointController(cfg.waypoints, setup.drive, tolerance=cfg.waypoint_tolerance)
            for _ in range(setup.n)
        ]
    )


def wander(setup: SwarmSetup) -> ControlledSwarm:
    """``controller.name = "wander"``: every robot drives through its own random waypoints
    (drawn from its ``brains`` stream) across the region."""
    if setup.robot_factory is not None:
        return _scripted(setup)
    s = setup.scenario.world.size
    rngs = setup.streams.per_robot("brains", setup.n)
    return ControlledSwarm(
        [
            WaypointController(
                [
                    tuple(p)
                    for p in rng.uniform(WANDER_MARGIN, s - WANDER_MARGIN, (WANDER_WAYPOINTS, 2))
                ],
                setup.drive,
                tolerance=WANDER_TOLERANCE,
            )
            for rng in rngs
        ]
    )
