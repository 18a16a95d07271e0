"""Every robot's control tick, with the stateless stages run once for the whole swarm.

The simulator calls :meth:`Swarm.step` once per tick instead of each controller's ``step``.
Brains (:class:`controllers.brain.Brain`) keep their per-robot state; the stages without
state, and the time-varying maps, are written for all robots at once and run as one pass
over the swarm:

- the maps (§3.2.3.5): the brains' maps are rows of one :class:`controllers.maps.SwarmMaps`
  (per map counts (n, M, M) and one expiry table), updated once per tick for all its robots
  before any brain coordinates (brains built alone have a swarm of one each, updated alone);
- the physical situation (§3.2.2.9): the brains' stuck detectors are rows of one
  :class:`controllers.behaviors.physical_situation.SwarmSituation` (position windows as
  (n, capacity) rings, escape timers and the goal watch as (n,) arrays), advanced once per
  tick for all its robots after every brain has planned (:meth:`Brain.plan`: it needs the
  planner's goal and hold) and before any coordinates (:meth:`Brain.coordinate` reads its
  row's verdict); each robot's noise comes from its own generator, as alone;
- adaptive wander (§3.2.3.5.2): the brains' adaptive wanders are rows of one
  :class:`controllers.behaviors.adaptive_wander.SwarmAdaptiveWander` (wander points, their
  times and t_est as (n, 2) / (n,) arrays; row r searches robot r's maps). Each brain
  evaluates its state (:meth:`Brain.evaluate`: the situation's verdict and the bus lines,
  whether adaptive wander runs and whether afresh), the swarm resets and answers those rows in
  one pass (a row that searches draws from its robot's own generator), and each brain
  coordinates with its row's answer (:meth:`Brain.begin_coordination`);
- heuristic wander (§3.2.3.4): the brains' wanders are rows of one
  :class:`controllers.behaviors.heuristic_wander.SwarmHeuristicWander` (held directions, draw
  times and pulls as (n, 3) / (n,) arrays). It is the last behavior of every coordination
  strategy and runs only when a robot's coordination lets it, so each brain coordinates up to
  it (:meth:`Brain.begin_coordination`: whether it runs, and whether afresh), the swarm resets
  and answers those rows in one pass, and each brain finishes its force with its row's
  answer (:meth:`Brain.end_coordination`);
- the behaviors whose response is a function of the tick's perception alone
  (:class:`~controllers.behaviors.base.PerceptionBehavior`: obstacle avoidance, robot
  separation) answer for all robots together (``respond_all``), and each brain finds its
  robot's answer in ``Stimulus.precomputed``;
- the low-level controller: each brain coordinates its force (:meth:`Brain.coordinate`), the
  wheel commands of all of them come from :func:`controllers.lowlevel.wheel_commands`, and
  each brain finishes its output (:meth:`Brain.finish`). Brains do not share state (each
  reads only its own rows of the maps and the situation, and draws from its own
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

from controllers.behaviors.adaptive_wander import SwarmAdaptiveWander
from controllers.behaviors.base import QUIET, BehaviorOutput, PerceptionBehavior
from controllers.behaviors.heuristic_wander import SwarmHeuristicWander
from controllers.behaviors.physical_situation import SwarmSituation
from controllers.brain import HALT, Brain
from controllers.lowlevel import wheel_commands
from controllers.maps import SwarmMaps
from mjswarm.types import ControlOutput, DiffDriveParams, Perception, WheelCommand


class Swarm:
    """Steps a list of controllers together (see the module docstring). The grouping of the
    brains' perception behaviors and drives is worked out once and again only when the list
    changes."""

    def __init__(self) -> None:
        self._controllers: tuple = ()
        self._groups: list[tuple[PerceptionBehavior, list[int]]] = []
        self._drives: list[tuple[DiffDriveParams, list[int]]] = []
        self._maps: list[tuple[SwarmMaps, list[int], np.ndarray]] = []
        self._situations: list[tuple[SwarmSituation, list[int], np.ndarray]] = []
        self._wanders: list[tuple[SwarmHeuristicWander, list[int], np.ndarray]] = []
        self._adaptive: list[tuple[SwarmAdaptiveWander, list[int], np.ndarray]] = []
        self._brains: list[int] = []

    def _plan(self, controllers: Sequence) -> None:
        groups: dict[tuple, tuple[PerceptionBehavior, list[int]]] = {}
        drives: dict[DiffDriveParams, list[int]] = {}
        maps: dict[int, tuple[SwarmMaps, list[tuple[int, int]]]] = {}
        situations: dict[int, tuple[SwarmSituation, list[tuple[int, int]]]] = {}
        wanders: dict[int, tuple[SwarmHeuristicWander, list[tuple[int, int]]]] = {}
        adaptive: dict[int, tuple[SwarmAdaptiveWander, list[tuple[int, int]]]] = {}
        self._brains = []
        for i, c in enumerate(controllers):
            if isinstance(c, Brain):
                self._brains.append(i)
                for b in c.perception_behaviors():
                    groups.setdefault((b.name, b.batch_key), (b, []))[1].append(i)
                drives.setdefault(c.drive, []).append(i)
                swarm_maps = c.maps.swarm
                maps.setdefault(id(swarm_maps), (swarm_maps, []))[1].append((c.maps.robot, i))
                sit = c.situation.swarm
                situations.setdefault(id(sit), (sit, []))[1].append((c.situation.robot, i))
                hw = c.heuristic_wander
                wanders.setdefault(id(hw.swarm), (hw.swarm, []))[1].append((hw.robot, i))
                aw = c.adaptive_wander
                adaptive.setdefault(id(aw.swarm), (aw.swarm, []))[1].append((aw.robot, i))
        self._groups = list(groups.values())
        self._drives = list(drives.items())
        self._maps = _by_row(maps.values(), "maps")
        self._situations = _by_row(situations.values(), "physical situation")
        self._wanders = _by_row(wanders.values(), "heuristic wander")
        self._adaptive = _by_row(adaptive.values(), "adaptive wander")
        self._controllers = tuple(controllers)

    def step(
        self,
        controllers: Sequence,
        perceptions: Sequence[Perception],
        inboxes: Sequence[Sequence],
    ) -> list[ControlOutput]:
        """One control tick of every robot: ``controllers[i]`` gets ``perceptions[i]`` and
        ``inboxes[i]``; returns their outputs in order."""
        known = self._controllers
        if len(known) != len(controllers) or not all(map(operator.is_, known, controllers)):
            self._plan(controllers)
        for swarm_maps, members, rows in self._maps:
            swarm_maps.update([perceptions[i] for i in members], rows)
        planned: list = [None] * len(controllers)
        for i in self._brains:
            planned[i] = controllers[i].plan(perceptions[i], inboxes[i])
        for situation, members, rows in self._situations:
            situation.update_from(
                [perceptions[i] for i in members],
                [planned[i].exempt for i in members],
                [planned[i].reaching for i in members],
                rows,
            )
        precomputed: list[dict[str, BehaviorOutput]] = [{} for _ in controllers]
        for behavior, members in self._groups:
            name = behavior.name
            answers = behavior.respond_all([perceptions[i] for i in members])
            for i, out in zip(members, answers, strict=True):
                precomputed[i][name] = out
        requests: list = [None] * len(controllers)
        for i in self._brains:
            requests[i] = controllers[i].evaluate(planned[i], perceptions[i], precomputed[i])
        adaptive: list[BehaviorOutput] = [QUIET] * len(controllers)
        for aw, members, rows in self._adaptive:
            run, who = _requested(aw, members, rows, requests)
            if who:
                speeds = [controllers[i].mean_speed for i in who]
                answers = aw.respond(run, [perceptions[i] for i in who], speeds)
                for i, out in zip(who, answers, strict=True):
                    adaptive[i] = out
        for i in self._brains:
            requests[i] = controllers[i].begin_coordination(adaptive[i])
        wanders: list = [None] * len(controllers)
        for hw, members, rows in self._wanders:
            run, who = _requested(hw, members, rows, requests)
            if who:
                answers = hw.respond(run, [perceptions[i] for i in who])
                for i, out in zip(who, answers, strict=True):
                    wanders[i] = out
        outputs: list = [None] * len(controllers)
        for drive, members in self._drives:
            ticks = [controllers[i].end_coordination(planned[i], wanders[i]) for i in members]
            wheels = _wheels(drive, ticks, [perceptions[i] for i in members])
            for i, tick, w in zip(members, ticks, wheels, strict=True):
                outputs[i] = controllers[i].finish(tick, perceptions[i], w)
        for i, (c, p, inbox) in enumerate(zip(controllers, perceptions, inboxes, strict=True)):
            if outputs[i] is None:
                outputs[i] = c.step(p, inbox)
        return outputs


def _by_row(shared, what: str) -> list[tuple]:
    """Per swarm-wide state (the maps, the situation) and its (row, controller index) pairs:
    the state, its controllers' indices and their rows (increasing)."""
    out = []
    for state, members in shared:
        members.sort()  # by row
        rows = [r for r, _ in members]
        if len(set(rows)) != len(rows):
            raise ValueError(f"two brains share a row of the swarm's {what}")
        out.append((state, [i for _, i in members], np.array(rows)))
    return out


def _requested(
    wander: SwarmAdaptiveWander | SwarmHeuristicWander,
    members: list[int],
    rows: np.ndarray,
    requests: Sequence[bool | None],
) -> tuple[np.ndarray, list[int]]:
    """The rows of ``wander`` that run this tick (their controllers' ``requests`` are not
    None), those whose request is True reset first: the rows (k,) and their controllers'
    indices."""
    on = [j for j, i in enumerate(members) if requests[i] is not None]
    run = rows[on]
    if on:
        wander.reset(run[np.array([requests[members[j]] for j in on], dtype=bool)])
    return run, [members[j] for j in on]


def _wheels(
    drive: DiffDriveParams, ticks: list, perceptions: list[Perception]
) -> list[WheelCommand]:
    """The wheel commands of coordinated brains: their forces through the low-level controller
    in one pass; a robot holding at its task stops."""
    moving = [i for i, t in enumerate(ticks) if not t.hold]
    wheels = [HALT] * len(ticks)
    if moving:
        commands = wheel_commands(
            [ticks[i].result.force for i in moving], [perceptions[i] for i in moving], drive
        )
        for i, w in zip(moving, commands, strict=True):
            wheels[i] = w
    return wheels
