"""Every robot's control tick, with the stateless stages run once for the whole swarm.

The simulator calls :meth:`Swarm.step` once per tick instead of each controller's ``step``.
Brains (:class:`controllers.brain.Brain`) keep their per-robot state; the stages without
state, and the time-varying maps, are written for all robots at once and run as one pass
over the swarm:

- the maps (§3.2.3.5): the brains' maps are rows of one :class:`controllers.maps.SwarmMaps`
  (per map counts (n, M, M) and one expiry table), updated once per tick for all its robots
  before any brain coordinates (brains built alone have a swarm of one each, updated alone);
- the fitness (§4.2.2.7) of the brains' task allocators: their fitness coverage (each robot's
  fraction of fitness-coverage cells, read off the maps for all robots at once) and their
  fitness rows of one :class:`controllers.planner.fitness.SwarmFitness` (event counts and
  times, encounters, the six functions' inputs and values as (n, ·) arrays), observed and
  evaluated once per tick for all its robots before any brain plans
  (:func:`controllers.planner.auction.observe_all`; any other planner observes on its own);
- the physical situation (§3.2.2.9): the brains' stuck detectors are rows of one
  :class:`controllers.behaviors.physical_situation.SwarmSituation` (position windows as
  (n, capacity) rings, escape timers and the goal watch as (n,) arrays), advanced once per
  tick for all its robots after every brain has planned
  (:func:`controllers.brain_pass.plan_all`, one pass over the brains: it needs the planner's
  goal and hold) and before any coordinates (the coordination reads its rows' verdicts);
  each robot's noise comes from its own generator, as alone;
- the coordination (§3.2.1.1) with the state evaluation (§3.2.2.8) and the wanders: the
  brains' coordinations are rows of one :class:`controllers.coordination.SwarmCoordination`
  (each robot's state as (n,) arrays), their adaptive wanders (§3.2.3.5.2) rows of one
  :class:`controllers.behaviors.adaptive_wander.SwarmAdaptiveWander` (wander points, their
  times and t_est as (n, 2) / (n,) arrays; row r searches robot r's maps), their heuristic
  wanders (§3.2.3.4) rows of one
  :class:`controllers.behaviors.heuristic_wander.SwarmHeuristicWander` (held directions, draw
  times and pulls as (n, 3) / (n,) arrays). For the brains that share all of these and their
  situation, :func:`controllers.coordination_pass.coordinate` raises every robot's bus lines
  at once, resets and answers the adaptive-wander rows in one pass (a row that searches draws
  from its robot's own generator), answers obstacle avoidance, environment monitor, robot
  separation, target reaching and communication in one pass each, runs the evaluators and
  gates as arrays up to heuristic wander
  (the last behavior of every strategy, run only where a robot's coordination lets it),
  answers those wander rows in one pass and adds every robot's forces;
- the behaviors whose response is a function of the tick's perception alone
  (:class:`~controllers.behaviors.base.PerceptionBehavior`: obstacle avoidance, environment
  monitor, robot separation) answer for all robots of a pass together (``respond_all``, one call per group
  of equal parameters, worked out once), and hand the coordination their answers as columns
  (:class:`~controllers.behaviors.base.Answers`), as adaptive wander does;
- the low-level controller: the wheel commands of every coordinated force come from
  :func:`controllers.lowlevel.wheel_commands`, and every brain's output is finished in
  one pass as columns (:func:`controllers.brain_pass.finish_all`,
  :class:`~mjswarm.types.SwarmOutputs`: a robot's object is made only where it is read).
  Brains do not share state (each reads only its own rows of the swarm's states, and draws
  from its own
  generators), so planning all of them before coordinating any, and coordinating all before
  finishing any, changes nothing but the order of the work.

A robot's answer does not depend on which robots share the pass (each robot's sums run over
its own rows only), so a brain stepped alone (:meth:`Brain.step`, a pass of one) computes
the same forces. Brains whose behavior parameters differ are grouped by ``batch_key``, brains
with different drives by their drive; any other controller is stepped as it is.
"""

from __future__ import annotations

import operator
from collections.abc import Sequence

import numpy as np

from controllers.behaviors.physical_situation import NOT_STUCK, SwarmSituation
from controllers.brain import Brain
from controllers.brain_pass import finish_all, plan_all
from controllers.coordination_pass import (
    SHARED,
    Groups,
    Rows,
    coordinate,
    perception_groups,
    rows_of,
    shared_states,
)
from controllers.lowlevel import wheel_commands
from controllers.maps import SwarmMaps
from controllers.planner.auction import TaskAllocator, observe_all
from controllers.planner.fitness import SwarmFitness
from mjswarm.perceptions import Perceptions
from mjswarm.types import ControlOutput, DiffDriveParams, Perception


class Swarm:
    """Steps a list of controllers together (see the module docstring). The grouping of the
    brains' perception behaviors and drives is worked out once and again only when the list
    changes."""

    def __init__(self) -> None:
        self._controllers: tuple = ()
        self._drives: list[tuple[DiffDriveParams, Members]] = []
        self._maps: list[tuple[SwarmMaps, Members, np.ndarray]] = []
        self._situations: list[tuple[SwarmSituation, Members, np.ndarray]] = []
        # the task allocators' fitness: the state, its brains, their rows and clock offsets (s)
        self._fitness: list[tuple[SwarmFitness, Members, np.ndarray, np.ndarray]] = []
        self._observers: list[int] = []  # brains whose (other) planner observes on its own
        # brains sharing their coordination, situation and wanders, their rows there and the
        # groups of their perception behaviors
        self._passes: list[tuple[Members, Rows, Groups]] = []
        self._brains = Members([], 0)

    def _plan(self, controllers: Sequence) -> None:
        n = len(controllers)
        drives: dict[DiffDriveParams, list[int]] = {}
        maps: dict[int, tuple[SwarmMaps, list[tuple[int, int]]]] = {}
        situations: dict[int, tuple[SwarmSituation, list[tuple[int, int]]]] = {}
        fitness: dict[int, tuple[SwarmFitness, list[tuple[int, int]]]] = {}
        passes: dict[tuple[int, ...], list[int]] = {}
        brains: list[int] = []
        self._observers = []
        for i, c in enumerate(controllers):
            if isinstance(c, Brain):
                brains.append(i)
                drives.setdefault(c.drive, []).append(i)
                swarm_maps = c.maps.swarm
                maps.setdefault(id(swarm_maps), (swarm_maps, []))[1].append((c.maps.robot, i))
                sit = c.situation.swarm
                situations.setdefault(id(sit), (sit, []))[1].append((c.situation.robot, i))
                if isinstance(c.planner, TaskAllocator):
                    row = c.planner.fitness
                    fitness.setdefault(id(row.swarm), (row.swarm, []))[1].append((row.robot, i))
                elif c.planner is not None:
                    self._observers.append(i)
                shared = tuple(map(id, shared_states(c)))
                passes.setdefault(shared, []).append(i)
        self._brains = Members(brains, n)
        self._drives = [(drive, Members(members, n)) for drive, members in drives.items()]
        self._maps = _by_row(maps.values(), "maps", n)
        self._situations = _by_row(situations.values(), "physical situation", n)
        self._fitness = [
            (
                state,
                members,
                rows,
                np.array([c.planner.clock_offset for c in members.take(controllers)]),
            )
            for state, members, rows in _by_row(fitness.values(), "fitness", n)
        ]
        self._passes = []
        for members in passes.values():
            group = [controllers[i] for i in members]
            rows = rows_of(group)
            for what, r in zip(SHARED, rows[1::2], strict=True):
                if len(set(r.tolist())) != len(r):
                    raise ValueError(f"two brains share a row of the swarm's {what}")
            self._passes.append((Members(members, n), rows, perception_groups(group)))
        self._controllers = tuple(controllers)

    def step(
        self,
        controllers: Sequence,
        perceptions: Sequence[Perception],
        inboxes: Sequence[Sequence],
    ) -> Sequence[ControlOutput]:
        """One control tick of every robot: ``controllers[i]`` gets ``perceptions[i]`` and
        ``inboxes[i]``; returns their outputs in order (as columns,
        :class:`~mjswarm.types.SwarmOutputs`, when every controller is a brain).
        ``perceptions`` is the swarm's batch
        (:class:`~mjswarm.perceptions.Perceptions`, whose columns the passes read) or per-robot
        objects (made a batch)."""
        known = self._controllers
        if len(known) != len(controllers) or not all(map(operator.is_, known, controllers)):
            self._plan(controllers)
        n = len(controllers)
        batch = Perceptions.of(perceptions)
        coverage = np.zeros(n)  # each brain's fitness coverage (0-1)
        for swarm_maps, members, rows in self._maps:
            swarm_maps.update(batch, members.at, rows)
            coverage[members.index] = swarm_maps.fitness_coverage.fractions_occupied(rows)
        for fitness, members, rows, offsets in self._fitness:
            observe_all(fitness, rows, offsets, batch, coverage[members.index], members.at)
        covered = coverage.tolist()
        for i in self._observers:
            controllers[i].planner.observe(batch[i], covered[i])
        blocked = np.zeros(n, dtype=bool)  # stuck on the last tick
        for situation, members, rows in self._situations:
            blocked[members.index] = situation.kind[rows] != NOT_STUCK
        brains = self._brains
        take = brains.take
        planned: list = [None] * n
        brains.put(
            plan_all(
                take(controllers), batch, take(inboxes), take(covered), take(blocked), brains.at
            ),
            planned,
        )
        for situation, members, rows in self._situations:
            plans = members.take(planned)
            situation.update_from(
                batch,
                members.at,
                [pl.exempt for pl in plans],
                [pl.reaching for pl in plans],
                rows,
            )
        forces = np.zeros((n, 3))
        records: list = [None] * n  # each brain's pass's records, its row there, its stuck code
        rows_in: list = [0] * n
        stuck: list = [0] * n
        for members, rows, groups in self._passes:
            take = members.take
            c = coordinate(take(controllers), take(planned), batch, rows, groups, members.at)
            forces[members.index] = c.force
            k = len(members.index)
            members.put([c.records] * k, records)
            members.put(range(k), rows_in)
            members.put(c.stuck, stuck)
        wheels = np.zeros((n, 2))
        for drive, members in self._drives:
            holds = [pl.hold for pl in members.take(planned)]
            wheels[members.index] = _wheels(drive, holds, forces[members.index], batch, members.at)
        take = brains.take
        at = brains.index
        finished = finish_all(
            take(controllers),
            take(planned),
            forces[at],
            take(records),
            take(rows_in),
            take(stuck),
            batch,
            wheels[at],
            brains.at,
        )
        if len(at) == n:
            return finished
        outputs: list = [None] * n
        brains.put(finished, outputs)
        for i, out in enumerate(outputs):
            if out is None:  # not a brain: stepped as it is
                outputs[i] = controllers[i].step(batch[i], inboxes[i])
        return outputs


class Members:
    """Some of n controllers: their indices ``index`` (in their group's order; ``at`` the
    same as an index array, their rows of the tick's perceptions) and their entries of a
    per-controller sequence, gathered and scattered back."""

    def __init__(self, index: list[int], n: int) -> None:
        self.index = index
        self.at = np.array(index, dtype=np.intp)
        self._everyone = index == list(range(n))

    def take(self, seq: Sequence) -> Sequence:
        """The members' entries of ``seq`` (n), in order (``seq`` itself for all n)."""
        return seq if self._everyone else [seq[i] for i in self.index]

    def put(self, values: Sequence, out: list) -> None:
        """Set the members' entries of ``out`` (n) to ``values`` (one per member)."""
        if self._everyone:
            out[:] = values
            return
        for i, v in zip(self.index, values, strict=True):
            out[i] = v


def _by_row(shared, what: str, n: int) -> list[tuple]:
    """Per swarm-wide state (the maps, the situation) and its (row, controller index) pairs
    among n controllers: the state, its controllers (:class:`Members`) and their rows
    (increasing)."""
    out = []
    for state, members in shared:
        members.sort()  # by row
        rows = [r for r, _ in members]
        if len(set(rows)) != len(rows):
            raise ValueError(f"two brains share a row of the swarm's {what}")
        out.append((state, Members([i for _, i in members], n), np.array(rows)))
    return out


def _wheels(
    drive: DiffDriveParams,
    holds: list[bool],
    forces: np.ndarray,
    perceptions: Perceptions,
    at: np.ndarray,
) -> np.ndarray:
    """The wheel speeds (k, 2) rad/s of k coordinated brains, robots ``at`` of
    ``perceptions``: their forces (k, 3) through the low-level controller in one pass; a
    robot holding at its task stops."""
    moving = [i for i, hold in enumerate(holds) if not hold]
    wheels = np.zeros((len(holds), 2))
    if moving:
        wheels[moving] = wheel_commands(forces[moving], perceptions, at[moving], drive)
    return wheels
