"""Behavior coordination (thesis §3.2.1.1, Figs 9-11; strategies of §5.3).

``hybrid`` (the thesis's architecture):

- subsumption layer, highest first:
  1. obstacle avoidance ∥ environment monitor, equal priority, fused by Evaluator 1: if either is
     active the layer outputs their sum and target reaching, communication and adaptive wander
     are inhibited (with ``goal_exception``, a goal with nothing in between — nearer than the
     nearest obstacle, or no obstacle particle near the straight path to it — is not inhibited
     and its force joins the sum);
  2. communication vs target reaching, Evaluator 2: communication wins if it was the winner at
     the previous step, else the one whose location is nearer wins; the other is inhibited;
  3. adaptive wander (inhibited whenever a higher level is active);
- motor-schema layer: robot separation (always) plus heuristic wander, which Evaluator 3 lets
  act when adaptive wander is not active and no goal (level 2) is being pursued — so obstacle
  avoidance does not inhibit it;
- final response = subsumption layer + motor-schema layer (+ physical-situation noise).

``subsumption``: evaluators off, one behavior at a time by fixed priority (``PRIORITY``).
``motor_schema``: evaluators off, the sum of every active behavior.

In every strategy the state evaluation's bus lines (suppress, inhibit, reset) act first.
Heuristic wander is run only when it can act and is reset when it starts acting again (it
"generates a new wander direction at the beginning of the behavior", §3.2.3.4). It is the last
behavior of every strategy, so a tick is :meth:`Coordinator.begin` (every other unit, and
whether heuristic wander runs), its response, and :meth:`Coordinator.end`: alone
(:meth:`Coordinator.step`) or for the whole swarm at once (:mod:`controllers.swarm`). A unit's
answer may also be given to :meth:`Coordinator.begin` (the swarm answers every robot's
adaptive wander in one pass, its bus lines applied there).
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, field

import numpy as np

from controllers.behaviors.base import (
    NOTHING_PRECOMPUTED,
    QUIET,
    ZERO3,
    BehaviorOutput,
    BehaviorUnit,
    Stimulus,
)
from controllers.behaviors.state_evaluation import Buses
from controllers.fields import vector_length

OBSTACLE, MONITOR, SEPARATION = "obstacle_avoidance", "environment_monitor", "robot_separation"
COMMUNICATION, TARGET = "communication", "target_reaching"
ADAPTIVE, HEURISTIC = "adaptive_wander", "heuristic_wander"

#: Fixed priority of the pure subsumption strategy, highest first.
PRIORITY = (OBSTACLE, MONITOR, SEPARATION, COMMUNICATION, TARGET, ADAPTIVE, HEURISTIC)
assert PRIORITY[-1] == HEURISTIC  # run last: the swarm answers it for all robots at once
BEHAVIORS = PRIORITY
STRATEGIES = ("hybrid", "subsumption", "motor_schema")
#: ``activity["evaluator2"]`` for Evaluator 2's winner.
WINNER_CODE = {None: 0.0, TARGET: 1.0, COMMUNICATION: 2.0}
#: The behaviors the hybrid strategy senses every tick, in this order (heuristic wander is run
#: only when Evaluator 3 lets it act).
HYBRID_SENSED = (OBSTACLE, MONITOR, SEPARATION, TARGET, COMMUNICATION, ADAPTIVE)


def sum_forces(forces: Iterable[np.ndarray]) -> np.ndarray:
    """``f1 + f2 + …`` of (3,) force vectors, added left to right, as a new (3,) array.

    The sum runs on Python floats: the same IEEE additions in the same order as numpy's
    ``f1 + f2 + …`` (bit for bit, signed zeros included) without a ufunc call per term.
    """
    it = iter(forces)
    x, y, z = next(it).tolist()
    for f in it:
        a, b, c = f.tolist()
        x += a
        y += b
        z += c
    return np.array((x, y, z))


@dataclass(frozen=True)
class Evaluator1Out:
    """Evaluator 1: ``active`` when obstacle avoidance or environment monitor is; ``force`` is
    their summed response (the subsumption layer's output then); ``inhibits_goal`` whether it
    inhibits target reaching and communication (adaptive wander is inhibited whenever active)."""

    active: bool
    force: np.ndarray
    inhibits_goal: bool


def path_clear(
    position: np.ndarray, goal: np.ndarray, points: np.ndarray, half_width: float
) -> bool:
    """True when no obstacle particle of ``points`` (k, 3) lies between ``position`` and
    ``goal`` (both (3,), m) within ``half_width`` m of the straight path, in plan view."""
    pts = np.asarray(points, dtype=float)
    if pts.ndim != 2:
        pts = pts.reshape(-1, 3)
    d = np.asarray(goal, dtype=float)[:2] - position[:2]
    length = vector_length(d)
    if len(pts) == 0 or length < 1e-9:
        return True
    u = d / length
    rel = pts[:, :2] - position[:2]
    along = rel @ u
    across = np.abs(rel @ np.array([-u[1], u[0]]))
    return not bool(((along > 0.0) & (along < length) & (across < half_width)).any())


def evaluator1(
    obstacle: BehaviorOutput,
    monitor: BehaviorOutput,
    goal_distance: float | None = None,
    goal_exception: bool = False,
    goal_path_clear: bool = False,
) -> Evaluator1Out:
    """Cooperative fusion of the two equal-priority top behaviors (§3.2.1.1).

    With ``goal_exception`` a goal ``goal_distance`` m away is not inhibited when nothing lies
    between the robot and it (a documented choice, thesis-notes): it is nearer than the nearest
    slope point / banned region (environment monitor's ``info["nearest"]``) and either nearer
    than the nearest obstacle particle or ``goal_path_clear`` (no particle near the straight
    path to it, :func:`path_clear`).
    """
    active = obstacle.triggered or monitor.triggered
    if not active:
        return Evaluator1Out(False, np.zeros(3), False)
    inhibits = not (
        goal_exception
        and goal_distance is not None
        and goal_spared(obstacle, monitor, goal_distance, lambda: goal_path_clear)
    )
    return Evaluator1Out(True, obstacle.force + monitor.force, inhibits)


def goal_spared(
    obstacle: BehaviorOutput,
    monitor: BehaviorOutput,
    goal_distance: float,
    path_clear: Callable[[], bool],
) -> bool:
    """Evaluator 1's goal exception: True when a goal ``goal_distance`` m away is nearer than
    the nearest slope point / banned region and either nearer than the nearest obstacle
    particle or ``path_clear()`` (called only when the distances alone do not decide)."""
    near_obstacle = obstacle.info.get("nearest", np.inf) if obstacle.triggered else np.inf
    near_monitor = monitor.info.get("nearest", np.inf) if monitor.triggered else np.inf
    return goal_distance < near_monitor and (goal_distance < near_obstacle or path_clear())


def evaluator2(
    target: BehaviorOutput, communication: BehaviorOutput, previous: str | None
) -> str | None:
    """Evaluator 2 (Fig 11): which of ``"communication"`` / ``"target_reaching"`` acts, or None.

    Communication keeps priority if it won at the previous step; otherwise, when both are
    active, the one with the smaller ``info["distance"]`` (m) wins (ties: target reaching).
    """
    if communication.triggered and (previous == COMMUNICATION or not target.triggered):
        return COMMUNICATION
    if not target.triggered:
        return None
    if not communication.triggered:
        return TARGET
    dc = communication.info.get("distance", np.inf)
    dt = target.info.get("distance", np.inf)
    return COMMUNICATION if dc < dt else TARGET


def evaluator3(adaptive_active: bool, goal_active: bool) -> bool:
    """Evaluator 3: True when heuristic wander may act — adaptive wander is not active (no
    wander point, or inhibited) and no level-2 goal is being pursued (§3.2.1.1)."""
    return not adaptive_active and not goal_active


@dataclass(frozen=True)
class CoordinationResult:
    """Final ``force`` (3,), each active behavior's force by name, and the activity of the
    behaviors and evaluators (name → 0/1, ``evaluator2``: 0 none, 1 target, 2 communication)."""

    force: np.ndarray
    behavior_forces: dict[str, np.ndarray] = field(default_factory=dict)
    activity: dict[str, float] = field(default_factory=dict)


class Coordinator:
    """Runs the behavior units of one robot under a coordination ``strategy``.

    ``goal_exception`` and ``goal_clearance`` (m, half-width of the path checked by
    :func:`path_clear`; 0 turns the path check off) shape Evaluator 1's goal exception;
    ``goal_inhibits_heuristic`` is Evaluator 3's goal rule.
    """

    def __init__(
        self,
        units: Mapping[str, BehaviorUnit],
        strategy: str = "hybrid",
        *,
        goal_exception: bool = True,
        goal_inhibits_heuristic: bool = True,
        goal_clearance: float = 0.0,
    ) -> None:
        if strategy not in STRATEGIES:
            raise ValueError(f"unknown strategy {strategy!r}; expected one of {STRATEGIES}")
        missing = set(BEHAVIORS) - set(units)
        if missing:
            raise ValueError(f"missing behavior units: {sorted(missing)}")
        self.units = dict(units)
        self.strategy = strategy
        self.previous_winner: str | None = None
        self.heuristic_was_on = False
        self.goal_exception = goal_exception
        self.goal_inhibits_heuristic = goal_inhibits_heuristic
        self.goal_clearance = goal_clearance
        self._pending: object = None  # begin's partial result for end
        self._given: Mapping[str, BehaviorOutput] = NOTHING_PRECOMPUTED  # begin's given answers

    def _sense(self, names: Iterable[str], stimulus: Stimulus, buses: Buses) -> None:
        """Run the input side of the units ``names``, in order, with their bus lines; a unit
        whose answer was given to :meth:`begin` receives it instead."""
        units, suppress, reset, given = self.units, buses.suppress, buses.reset, self._given
        for name in names:
            out = given.get(name)
            if out is None:
                units[name].sense(stimulus, suppress=name in suppress, reset=name in reset)
            else:
                units[name].receive(out, suppressed=name in suppress)

    def _heuristic_request(self, on: bool, buses: Buses) -> bool | None:
        """Whether heuristic wander runs this tick (``on``: Evaluator 3 or the strategy lets it;
        its bus lines may still stop it): None when it does not (its unit idles), else whether
        it starts afresh (its reset line, or it did not run the tick before)."""
        on = on and HEURISTIC not in buses.inhibit and HEURISTIC not in buses.suppress
        if not on:
            self.units[HEURISTIC].idle()
            self.heuristic_was_on = False
            return None
        fresh = HEURISTIC in buses.reset or not self.heuristic_was_on
        self.heuristic_was_on = True
        return fresh

    def step(
        self, stimulus: Stimulus, buses: Buses, noise: np.ndarray | None = None
    ) -> CoordinationResult:
        """Coordinate one tick (:meth:`begin`, heuristic wander run here, :meth:`end`);
        ``noise`` (3,) is added to the final response."""
        return self.end(self.wander(stimulus, self.begin(stimulus, buses)), noise)

    def wander(self, stimulus: Stimulus, request: bool | None) -> BehaviorOutput | None:
        """Heuristic wander's response for :meth:`begin`'s ``request`` (reset first when it is
        True), run by its unit's behavior alone; None when it does not run."""
        if request is None:
            return None
        behavior = self.units[HEURISTIC].behavior
        if request:
            behavior.reset()
        return behavior.respond(stimulus)

    def begin(
        self,
        stimulus: Stimulus,
        buses: Buses,
        given: Mapping[str, BehaviorOutput] = NOTHING_PRECOMPUTED,
    ) -> bool | None:
        """Coordinate the tick up to heuristic wander, the strategy's last behavior: every
        other unit runs, or receives its answer from ``given`` (by name: run elsewhere, its
        reset line already acted on, QUIET when suppressed); returns whether heuristic wander
        runs (see :meth:`_heuristic_request`). Its response goes to :meth:`end`."""
        self._given = given
        if self.strategy == "hybrid":
            self._pending, on = self._hybrid(stimulus, buses)
        elif self.strategy == "subsumption":
            self._pending, on = self._subsumption(stimulus, buses)
        else:
            self._pending, on = self._motor_schema(stimulus, buses)
        return self._heuristic_request(on, buses)

    def end(
        self, wander: BehaviorOutput | None, noise: np.ndarray | None = None
    ) -> CoordinationResult:
        """Finish the tick :meth:`begin` started with heuristic wander's response ``wander``
        (None when it did not run); ``noise`` (3,) is added to the final response."""
        unit = self.units[HEURISTIC]
        hw = QUIET
        if wander is not None:
            unit.receive(wander)
            hw = unit.emit()
        e1 = e2 = e3 = 0.0
        if self.strategy == "hybrid":
            layer, separation, e1_active, winner = self._pending
            force = sum_forces((*layer, separation, hw.force))
            e1, e2, e3 = float(e1_active), WINNER_CODE[winner], float(hw.triggered)
        elif self.strategy == "subsumption":
            chosen = self._pending
            if chosen is None and hw.triggered:
                chosen = HEURISTIC
            force = self.units[chosen].out.force if chosen else np.zeros(3)
        else:
            force = sum_forces((*self._pending, hw.force))
        forces: dict[str, np.ndarray] = {}
        activity: dict[str, float] = {}
        for n, u in self.units.items():  # one pass: active forces and every unit's activity
            out = u.out
            if out.triggered:
                activity[n] = 1.0
                forces[n] = out.force
            else:
                activity[n] = 0.0
        activity["evaluator1"] = e1
        activity["evaluator2"] = e2
        activity["evaluator3"] = e3
        if noise is not None:
            noise = np.asarray(noise, dtype=float)
            if any(noise.tolist()):  # noise.any() of the (3,) vector, without a reduction
                force = force + noise
                forces["physical_situation"] = noise
        return CoordinationResult(np.asarray(force, dtype=float), forces, activity)

    def _hybrid(self, stimulus: Stimulus, buses: Buses) -> tuple[tuple, bool]:
        """The hybrid coordination up to heuristic wander: (the subsumption layer's forces,
        robot separation's force, Evaluator 1's activity, Evaluator 2's winner) and whether
        Evaluator 3 lets heuristic wander act."""
        u, inh = self.units, buses.inhibit
        self._sense(HYBRID_SENSED, stimulus, buses)
        # level 2 decision first (Evaluator 2 over what the state evaluation lets through)
        tr = QUIET if TARGET in inh else u[TARGET].raw
        cm = QUIET if COMMUNICATION in inh else u[COMMUNICATION].raw
        winner = evaluator2(tr, cm, self.previous_winner)
        self.previous_winner = winner
        goal_distance = None if winner is None else u[winner].raw.info.get("distance")
        # level 1: Evaluator 1 (as :func:`evaluator1`; its force is summed below)
        obstacle = u[OBSTACLE].emit(inhibit=OBSTACLE in inh)
        monitor = u[MONITOR].emit(inhibit=MONITOR in inh)
        e1_active = obstacle.triggered or monitor.triggered
        inhibits_goal = e1_active and not (
            self.goal_exception
            and goal_distance is not None
            and goal_spared(
                obstacle, monitor, goal_distance, lambda: self._goal_path_clear(stimulus, winner)
            )
        )
        u[TARGET].emit(inhibit=winner != TARGET or inhibits_goal)
        u[COMMUNICATION].emit(inhibit=winner != COMMUNICATION or inhibits_goal)
        goal_active = winner is not None and not inhibits_goal
        # level 3: adaptive wander, subsumed by both levels above
        adaptive = u[ADAPTIVE].emit(inhibit=ADAPTIVE in inh or e1_active or goal_active)
        layer = [obstacle.force, monitor.force] if e1_active else [ZERO3]
        if goal_active:
            layer.append(u[winner].out.force)
        layer.append(adaptive.force)
        # motor-schema layer: robot separation + heuristic wander through Evaluator 3
        sep = u[SEPARATION].emit(inhibit=SEPARATION in inh)
        hw_on = evaluator3(adaptive.triggered, goal_active and self.goal_inhibits_heuristic)
        return (layer, sep.force, e1_active, winner), hw_on

    def _goal_path_clear(self, stimulus: Stimulus, winner: str | None) -> bool:
        """:func:`path_clear` to the goal of Evaluator 2's ``winner`` (False when the check is
        off, ``goal_clearance`` 0, or there is no goal)."""
        goal = stimulus.target_goal if winner == TARGET else stimulus.communication_goal
        p = stimulus.perception
        return (
            self.goal_clearance > 0
            and goal is not None
            and path_clear(p.position, goal, p.obstacle_points, self.goal_clearance)
        )

    def _subsumption(self, stimulus: Stimulus, buses: Buses) -> tuple[str | None, bool]:
        """Up to heuristic wander (the lowest priority): the behavior chosen so far, and
        whether heuristic wander may act (none was)."""
        chosen: str | None = None
        units, inh = self.units, buses.inhibit
        for name in PRIORITY[:-1]:  # lower priorities still run (their state advances)
            self._sense((name,), stimulus, buses)
            out = units[name].emit(inhibit=name in inh or chosen is not None)
            if chosen is None and out.triggered:
                chosen = name
        return chosen, chosen is None

    def _motor_schema(self, stimulus: Stimulus, buses: Buses) -> tuple[list, bool]:
        """Up to heuristic wander (the last term): the forces so far; it may always act."""
        forces = [ZERO3]
        for name in PRIORITY[:-1]:
            self._sense((name,), stimulus, buses)
            forces.append(self.units[name].emit(inhibit=name in buses.inhibit).force)
        return forces, True
