"""Behavior coordination (thesis §3.2.1.1, Figs 9-11; strategies of §5.3) of many robots at once.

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

In every strategy the state evaluation's bus lines (suppress, inhibit, reset; thesis Fig 12:
suppress blanks a behavior's input, inhibit blocks its output, reset returns it to its initial
state) act first. Heuristic wander is run only when it can act and is reset when it starts
acting again (it "generates a new wander direction at the beginning of the behavior",
§3.2.3.4). It is the last behavior of every strategy, so a tick is :meth:`SwarmCoordination.
begin` (every other behavior, and which robots run heuristic wander), its responses (one pass
over those robots) and :meth:`SwarmCoordination.end`.

Everything here is written for k robots of a swarm of n at once: responses are (6, k) columns
(:class:`Raw`, one row per behavior of :data:`UNITS` but heuristic wander), the evaluators and
gates are boolean arrays, the sums add each robot's forces in the order the thesis's layers
name them (the same IEEE additions as one robot's, so a robot's force does not depend on the
others in the pass); one robot is k = 1. Each robot's state (Evaluator 2's last winner,
whether heuristic wander ran, whether it held) is its element of an (n,) array.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from typing import NamedTuple

import numpy as np

from controllers.behaviors.base import Answers, BehaviorOutput
from controllers.behaviors.state_evaluation import (
    ADAPTIVE,
    COLUMN,
    COMMUNICATION,
    HEURISTIC,
    MONITOR,
    OBSTACLE,
    SEPARATION,
    TARGET,
    UNITS,
    Lines,
    bus_lines,
    unit_mask,
)
from controllers.evaluators import (
    COMMUNICATION_WINS,
    NONE,
    TARGET_WINS,
    evaluator2,
    evaluator3,
    goal_spared,
    paths_clear,
)
from mjswarm.perceptions import Perceptions
from mjswarm.types import Perception

#: Fixed priority of the pure subsumption strategy, highest first.
PRIORITY = (OBSTACLE, MONITOR, SEPARATION, COMMUNICATION, TARGET, ADAPTIVE, HEURISTIC)
assert PRIORITY[-1] == UNITS[-1] == HEURISTIC  # run last: the swarm answers it in one pass
STRATEGIES = ("hybrid", "subsumption", "motor_schema")
WINNER_CODE = {None: 0.0, TARGET: 1.0, COMMUNICATION: 2.0}
EVALUATORS = ("evaluator1", "evaluator2", "evaluator3")
#: The keys of a tick's activity, in order: every behavior, then the evaluators.
ACTIVITY = (*UNITS, *EVALUATORS)
SENSED = UNITS[:-1]  # the behaviors run before heuristic wander, in the columns of Raw
#: those the swarm answers in a pass of their own: functions of the perception only, and
#: attractions to the plan's goals (adaptive wander: the swarm's rows, in one pass)
PERCEIVED = (OBSTACLE, MONITOR, SEPARATION)
GOALS = (TARGET, COMMUNICATION)
O, M, S, T, C, A, H = (COLUMN[n] for n in UNITS)  # noqa: E741 (the column of each behavior)
_BY_PRIORITY = [COLUMN[n] for n in PRIORITY[:-1]]


class Raw(NamedTuple):
    """k robots' ungated responses of the behaviors of :data:`SENSED` (one row per behavior):
    ``force`` (6, k, 3), ``triggered`` (6, k) bool, ``distance`` (6, k) m (``info["distance"]``:
    the goal behaviors' distance to their goal) and ``nearest`` (6, k) m (``info["nearest"]``,
    obstacle avoidance's and environment monitor's nearest point); inf where absent."""

    force: np.ndarray
    triggered: np.ndarray
    distance: np.ndarray
    nearest: np.ndarray


def raw_responses(
    columns: Sequence[Answers | Sequence[BehaviorOutput]], quiet: np.ndarray | None = None
) -> Raw:
    """:class:`Raw` from ``columns[b]``: behavior ``SENSED[b]``'s answers of the k robots
    (:class:`Answers`, or one response per robot); where ``quiet`` (6, k) bool (a suppressed
    input) a behavior answers nothing whatever its column says."""
    if len(columns) != len(SENSED):
        raise ValueError(f"{len(columns)} columns for the {len(SENSED)} behaviors {SENSED}")
    cols = [c if isinstance(c, Answers) else Answers.of(c) for c in columns]
    k = len(cols[0])
    force = np.empty((6, k, 3))
    triggered = np.empty((6, k), dtype=bool)
    for b, c in enumerate(cols):
        force[b] = c.force
        triggered[b] = c.triggered
    distance = np.empty((6, k))
    distance.fill(np.nan)  # absent: inf, below
    nearest = distance.copy()
    for b in (T, C):
        distance[b] = cols[b].column("distance")
    for b in (O, M):
        nearest[b] = cols[b].column("nearest")
    if quiet is not None and np.count_nonzero(quiet):
        force[quiet] = 0.0
        triggered[quiet] = False
        distance[quiet] = np.nan
        nearest[quiet] = np.nan
    distance[np.isnan(distance)] = np.inf
    nearest[np.isnan(nearest)] = np.inf
    return Raw(force, triggered, distance, nearest)


class Coordination(NamedTuple):
    """The coordinated tick of k robots: ``force`` (k, 3) the final force; ``active`` (7, k)
    bool whether each behavior of :data:`UNITS` reached the output bus (fired and not gated);
    ``forces`` (7, k, 3) what each put on it (zero where gated); ``evaluators`` (3, k) the
    activity of Evaluators 1-3 (Evaluator 2: its winner's code); ``noisy`` (k,) bool whether
    the physical situation's ``noise`` (k, 3) was added."""

    force: np.ndarray
    active: np.ndarray
    forces: np.ndarray
    evaluators: np.ndarray
    noisy: np.ndarray
    noise: np.ndarray

    def activity(self) -> list[dict[str, float]]:
        """Each robot's activity: behavior / evaluator name → value (1/0; Evaluator 2 0 none,
        1 target, 2 communication), in the order of :data:`ACTIVITY` (fresh dicts)."""
        values = np.concatenate((self.active, self.evaluators)).T.astype(float).tolist()
        return [dict(zip(ACTIVITY, row, strict=True)) for row in values]

    def behavior_forces(self) -> list[dict[str, np.ndarray]]:
        """Each robot's active forces: behavior name → (3,), with ``physical_situation`` its
        noise when added (fresh dicts of read-only rows)."""
        out = []
        forces, noise = self.forces, self.noise
        for j, (row, noisy) in enumerate(
            zip(self.active.T.tolist(), self.noisy.tolist(), strict=True)
        ):
            d = {n: forces[b, j] for b, (n, on) in enumerate(zip(UNITS, row, strict=True)) if on}
            if noisy:
                d["physical_situation"] = noise[j]
            out.append(d)
        return out


class CoordinationRow(NamedTuple):
    """One robot's row ``robot`` of a :class:`SwarmCoordination` ``swarm``."""

    swarm: SwarmCoordination
    robot: int


class _Pass(NamedTuple):
    """:meth:`SwarmCoordination.begin`'s partial tick for :meth:`SwarmCoordination.end`."""

    passes: np.ndarray  # (6, k) bool: the behavior's output port is open
    raw: Raw
    gated: np.ndarray | None  # (6, k, 3): what each put on the bus (hybrid, motor schema)
    layer: np.ndarray | None  # (k, 3): the sum so far (hybrid, motor schema)
    separation: np.ndarray | None  # (k, 3): robot separation's gated force (hybrid)
    e1: np.ndarray  # (k,) bool
    winner: np.ndarray  # (k,) int8
    chosen: np.ndarray | None  # (k,) int: subsumption's behavior column, -1 none


class SwarmCoordination:
    """The coordination of ``robots`` robots under one ``strategy`` (see the module docstring).

    ``disabled``: the behaviors the scenario disables (always inhibited); ``goal_exception``
    and ``goal_clearance`` (m, half-width of the path checked by
    :func:`~controllers.evaluators.paths_clear`; 0 turns the path check off) shape Evaluator
    1's goal exception; ``goal_inhibits_heuristic`` is
    Evaluator 3's goal rule. Per robot: ``previous_winner`` (n,) Evaluator 2's last winner,
    ``heuristic_was_on`` (n,) whether heuristic wander ran the tick before, ``was_holding``
    (n,) whether the robot held at its task.
    """

    def __init__(
        self,
        robots: int,
        strategy: str = "hybrid",
        disabled: Iterable[str] = (),
        *,
        goal_exception: bool = True,
        goal_inhibits_heuristic: bool = True,
        goal_clearance: float = 0.0,
    ) -> None:
        if strategy not in STRATEGIES:
            raise ValueError(f"unknown strategy {strategy!r}; expected one of {STRATEGIES}")
        unknown = set(disabled) - set(UNITS)
        if unknown:
            raise ValueError(f"unknown behaviors {sorted(unknown)}; expected some of {UNITS}")
        self.robots = n = int(robots)
        self.strategy = strategy
        self.disabled = unit_mask(disabled)
        self.goal_exception = goal_exception
        self.goal_inhibits_heuristic = goal_inhibits_heuristic
        self.goal_clearance = goal_clearance
        self.previous_winner = np.zeros(n, dtype=np.int8)
        self.heuristic_was_on = np.zeros(n, dtype=bool)
        self.was_holding = np.zeros(n, dtype=bool)
        self._pending: _Pass | None = None

    def row(self, robot: int) -> CoordinationRow:
        """Robot ``robot``'s row."""
        if not 0 <= robot < self.robots:
            raise ValueError(f"robot {robot} not in 0..{self.robots - 1}")
        return CoordinationRow(self, robot)

    def lines(
        self, rows: np.ndarray, hold: np.ndarray, stuck: np.ndarray, onset: np.ndarray
    ) -> Lines:
        """The state evaluation of robots ``rows`` (k,): their bus lines this tick from
        whether each holds (k,) bool and its physical situation (``stuck`` codes, ``onset``)."""
        lines = bus_lines(hold, stuck, onset, self.was_holding[rows], self.disabled)
        self.was_holding[rows] = hold
        return lines

    def begin(
        self,
        rows: np.ndarray,
        lines: Lines,
        raw: Raw,
        perceptions: Perceptions | Sequence[Perception] = (),
        goals: Sequence[tuple[np.ndarray | None, np.ndarray | None]] = (),
        at: np.ndarray | None = None,
    ) -> np.ndarray:
        """Coordinate the tick of robots ``rows`` (k,) up to heuristic wander, from their
        ``lines`` and their responses ``raw`` (computed under those lines: suppressed ones
        blank, reset ones reset first). Their perceptions, robots ``at`` (k,) of
        ``perceptions`` (a batch, or per-robot objects made one; None: every robot, in order;
        positions and obstacle points), and ``goals`` (target, communication: (3,) m or None)
        serve Evaluator 1's path check (read only where it runs: ``goal_clearance`` > 0).
        Returns (k,) int8 whether heuristic wander runs: -1 no, 0 yes, 1 yes and afresh
        (reset first). Its responses go to :meth:`end`."""
        inh = lines.inhibit.T  # (7, k)
        passes = ~inh[:H]
        trig = raw.triggered
        k = len(rows)
        gated = layer = separation = chosen = None
        if self.strategy == "hybrid":
            acting = trig & passes  # (6, k): fired, output port open
            winner = evaluator2(
                acting[T], acting[C], raw.distance[T], raw.distance[C], self.previous_winner[rows]
            )
            self.previous_winner[rows] = winner
            o, m = acting[O], acting[M]
            e1 = o | m
            has_goal = winner != NONE
            candidates = e1 & has_goal
            inhibits_goal = e1  # Evaluator 1 inhibits every goal but those it spares
            if self.goal_exception and np.count_nonzero(candidates):
                goal_distance = np.where(winner == TARGET_WINS, raw.distance[T], raw.distance[C])

                def clear(js: np.ndarray) -> np.ndarray:
                    pursued = [goals[j][0 if winner[j] == TARGET_WINS else 1] for j in js.tolist()]
                    has = np.array([g is not None for g in pursued])
                    out = np.zeros(len(js), dtype=bool)
                    if self.goal_clearance <= 0 or not has.any():
                        return out
                    batch = Perceptions.of(perceptions)
                    robots = batch.rows(at)[js[has]]
                    counts, points = batch.obstacles(robots)
                    out[has] = paths_clear(
                        batch.position[robots],
                        np.array([g for g in pursued if g is not None], dtype=float),
                        counts,
                        points,
                        self.goal_clearance,
                    )
                    return out

                spared = goal_spared(
                    goal_distance,
                    np.where(o, raw.nearest[O], np.inf),
                    np.where(m, raw.nearest[M], np.inf),
                    candidates,
                    clear,
                )
                inhibits_goal = e1 & ~spared
            free = ~inhibits_goal
            goal_active = has_goal & free
            target_wins = winner == TARGET_WINS
            passes[T] = target_wins & free
            passes[C] = (winner == COMMUNICATION_WINS) & free
            passes[A] &= ~(e1 | goal_active)
            gated = np.where(passes[:, :, None], raw.force, 0.0)
            layer = np.where(e1[:, None], gated[O] + gated[M], 0.0)
            win = np.where(target_wins[:, None], gated[T], gated[C])
            layer = np.where(goal_active[:, None], layer + win, layer)
            layer = layer + gated[A]
            separation = gated[S]
            on = evaluator3(trig[A] & passes[A], goal_active & self.goal_inhibits_heuristic)
        else:
            e1, winner = np.zeros(k, dtype=bool), np.zeros(k, dtype=np.int8)
        if self.strategy == "subsumption":
            acting = (trig & passes)[_BY_PRIORITY]
            seen = np.logical_or.accumulate(acting, axis=0)
            before = np.zeros_like(seen)
            before[1:] = seen[:-1]
            passes[_BY_PRIORITY] &= ~before
            first = np.argmax(acting, axis=0)
            chosen = np.where(seen[-1], np.array(_BY_PRIORITY)[first], -1)
            on = ~seen[-1]
        elif self.strategy == "motor_schema":
            gated = np.where(passes[:, :, None], raw.force, 0.0)
            layer = np.zeros((k, 3))
            for b in _BY_PRIORITY:
                layer = layer + gated[b]
            on = np.ones(k, dtype=bool)
        self._pending = _Pass(passes, raw, gated, layer, separation, e1, winner, chosen)
        on &= ~inh[H] & ~lines.suppress[:, H]
        fresh = lines.reset[:, H] | ~self.heuristic_was_on[rows]
        self.heuristic_was_on[rows] = on
        return np.where(on, fresh.astype(np.int8), np.int8(-1))

    def end(self, heuristic: Answers, noise: np.ndarray | None = None) -> Coordination:
        """Finish the tick :meth:`begin` started with heuristic wander's answers (k rows,
        nothing where it did not run); ``noise`` (k, 3) is added to the final forces."""
        p = self._pending
        self._pending = None
        k = len(heuristic)
        hw_force, hw_on = heuristic.force, heuristic.triggered
        gated = np.empty((7, k, 3))
        if p.gated is None:
            gated[:H] = np.where(p.passes[:, :, None], p.raw.force, 0.0)
        else:
            gated[:H] = p.gated
        gated[H] = hw_force
        active = np.empty((7, k), dtype=bool)
        active[:H] = p.raw.triggered & p.passes
        active[H] = hw_on
        evaluators = np.zeros((3, k))
        if self.strategy == "hybrid":
            force = p.layer + p.separation + hw_force
            evaluators[0], evaluators[1], evaluators[2] = p.e1, p.winner, hw_on
        elif self.strategy == "subsumption":
            chosen = np.where((p.chosen < 0) & hw_on, H, p.chosen)
            force = np.where((chosen >= 0)[:, None], gated[chosen, np.arange(k)], 0.0)
        else:
            force = p.layer + hw_force
        noise = np.zeros((k, 3)) if noise is None else np.asarray(noise, dtype=float)
        if np.count_nonzero(noise):
            noisy = noise.any(axis=1)
            force = np.where(noisy[:, None], force + noise, force)
        else:
            noisy = np.zeros(k, dtype=bool)
        return Coordination(force, active, gated, evaluators, noisy, noise)
