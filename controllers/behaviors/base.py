"""A behavior of thesis Fig 12: what its input port carries and what its output port gives.

A behavior maps a :class:`Stimulus` (what its input port carries this tick) to a
:class:`BehaviorOutput` (its motor schema's force, unitless eq. (1) magnitude times a direction,
plus whether its perceptual schema fired). The unit's three control lines (§3.2.2) act around
it for the whole swarm at once: *suppress* blanks the input port and *reset* returns the
behavior to its initial state before it runs (:func:`controllers.coordination_pass.coordinate`),
*inhibit* blocks the output port (:mod:`controllers.coordination`, which looks at every
behavior's output before deciding what to inhibit); the lines themselves come from the state
evaluation (:mod:`controllers.behaviors.state_evaluation`).
"""

from __future__ import annotations

import math
from collections.abc import Hashable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np

from mjswarm.perceptions import Perceptions
from mjswarm.types import Perception

ZERO3 = np.zeros(3)
ZERO3.flags.writeable = False


@dataclass(frozen=True)
class Stimulus:
    """Input port contents for one tick.

    ``perception`` is the robot's sensing; ``target_goal`` (3,) m the target to reach (nearest
    detected target or the planner's target goal, §3.2.3.1); ``communication_goal`` (3,) m the
    communication task location (§3.2.3.6); ``mean_speed`` m/s the robot's average speed
    E{v_r} (adaptive wander's t_est, §3.2.3.5.2.3).
    """

    perception: Perception
    target_goal: np.ndarray | None = None
    communication_goal: np.ndarray | None = None
    mean_speed: float = 1.0

    @property
    def time(self) -> float:
        """Simulation time in s."""
        return self.perception.time


@dataclass(frozen=True)
class BehaviorOutput:
    """A behavior's response: ``force`` (3,) and ``triggered`` (its perceptual schema fired and
    it produces a non-zero force). ``info`` carries numbers evaluators or logs use (e.g.
    ``distance`` m to the goal)."""

    force: np.ndarray = field(default_factory=lambda: ZERO3)
    triggered: bool = False
    info: dict[str, float] = field(default_factory=dict)


QUIET = BehaviorOutput()


class Answers(Sequence):
    """One behavior's responses of k robots as columns: ``force`` (k, 3), ``triggered`` (k,)
    bool and info columns (:meth:`column`: name → (k,) float, NaN where a robot's response
    has no such entry; units as the behavior's ``info``). Reading robot ``j``
    (``answers[j]``) builds its :class:`BehaviorOutput` then, so the coordination reads the
    columns and only what reads one robot's response builds it. Answers may hold only some
    robots' rows (:meth:`placed`: the others answer nothing), spread out when read;
    :meth:`of` wraps responses already built one by one (their columns built on first read).
    """

    __slots__ = ("_force", "_triggered", "_info", "_outputs", "_rows", "_k", "_dense")

    def __init__(
        self,
        force: np.ndarray,
        triggered: np.ndarray,
        info: Mapping[str, np.ndarray] | None = None,
        outputs: Sequence[BehaviorOutput] | None = None,
        *,
        rows: np.ndarray | None = None,
        k: int | None = None,
    ) -> None:
        self._force, self._triggered = force, triggered
        self._info = None if info is None else dict(info)
        self._outputs = None if outputs is None else list(outputs)
        self._rows = rows  # None: every robot's row, in order; else whose rows these are
        self._k = len(triggered) if rows is None else int(k)
        self._dense: tuple[np.ndarray, np.ndarray] | None = None

    @classmethod
    def quiet(cls, k: int) -> Answers:
        """k robots answering nothing (:data:`QUIET`)."""
        return cls(np.zeros((0, 3)), np.zeros(0, dtype=bool), {}, rows=_NO_ROWS, k=k)

    @classmethod
    def of(cls, outputs: Sequence[BehaviorOutput]) -> Answers:
        """The columns of ``outputs`` (one per robot)."""
        k = len(outputs)
        force = np.array([o.force for o in outputs], dtype=float).reshape(k, 3)
        triggered = np.array([o.triggered for o in outputs], dtype=bool).reshape(k)
        return cls(force, triggered, None, outputs)

    def _spread(self) -> tuple[np.ndarray, np.ndarray]:
        if self._rows is None:
            return self._force, self._triggered
        if self._dense is None:
            force = np.zeros((self._k, 3))
            force[self._rows] = self._force
            triggered = np.zeros(self._k, dtype=bool)
            triggered[self._rows] = self._triggered
            self._dense = force, triggered
        return self._dense

    @property
    def force(self) -> np.ndarray:
        """(k, 3) each robot's force (zero where it answers nothing)."""
        return self._spread()[0]

    @property
    def triggered(self) -> np.ndarray:
        """(k,) bool whether each robot's behavior fired."""
        return self._spread()[1]

    def column(self, name: str, default: float = math.nan) -> np.ndarray:
        """Info column ``name`` (k,), ``default`` where a robot's response lacks it."""
        if self._info is None:
            return np.array([o.info.get(name, default) for o in self._outputs], dtype=float)
        c = self._info.get(name)
        if c is None:
            return np.full(self._k, default)
        if self._rows is not None:
            out = np.empty(self._k)
            out.fill(math.nan)
            out[self._rows] = c
            c = out
        return c if math.isnan(default) else np.where(np.isnan(c), default, c)

    def placed(self, rows: np.ndarray, k: int) -> Answers:
        """k robots' answers: these at ``rows`` (len(self),), nothing (:data:`QUIET`) elsewhere."""
        if self._rows is None and self._outputs is None:
            return Answers(self._force, self._triggered, self._info, rows=rows, k=k)
        return Answers.merged([(rows, self)], k)

    @staticmethod
    def merged(parts: Sequence[tuple[np.ndarray, Answers]], k: int) -> Answers:
        """k robots' answers from ``parts``: (rows, their answers) pairs, rows not overlapping;
        nothing (:data:`QUIET`) at rows no part covers."""
        force = np.zeros((k, 3))
        triggered = np.zeros(k, dtype=bool)
        info: dict[str, np.ndarray] = {}
        for rows, part in parts:
            force[rows] = part.force
            triggered[rows] = part.triggered
            for name in part._names():
                c = info.get(name)
                if c is None:
                    c = info[name] = np.empty(k)
                    c.fill(math.nan)
                c[rows] = part.column(name)
        return Answers(force, triggered, info)

    def _names(self) -> list[str]:
        if self._info is not None:
            return list(self._info)
        return list(dict.fromkeys(n for o in self._outputs for n in o.info))

    def __len__(self) -> int:
        return self._k

    def __getitem__(self, j: int) -> BehaviorOutput:  # type: ignore[override]
        if self._outputs is not None:
            return self._outputs[j]
        j = range(self._k)[j]
        at = j
        if self._rows is not None:
            (where,) = (self._rows == j).nonzero()
            if not len(where):
                return BehaviorOutput()
            at = int(where[0])
        info = {n: c.item(at) for n, c in self._info.items() if not math.isnan(c.item(at))}
        return BehaviorOutput(self._force[at].copy(), bool(self._triggered.item(at)), info)

    def __iter__(self) -> Iterator[BehaviorOutput]:
        return (self[j] for j in range(self._k))


_NO_ROWS = np.zeros(0, dtype=np.intp)


class Behavior:
    """Base class: subclasses set ``name`` and implement :meth:`respond` (and :meth:`reset`
    when they keep state)."""

    name: str = "behavior"

    def respond(self, stimulus: Stimulus) -> BehaviorOutput:
        """Motor response to the stimulus."""
        raise NotImplementedError

    def reset(self) -> None:
        """Return to the initial state (the reset line)."""


class PerceptionBehavior(Behavior):
    """A behavior without state whose response is a function of one tick's perception only,
    written for many robots at once.

    :meth:`respond_all` answers every robot's perception in one vectorised pass; one robot is
    a pass of one. A robot's answer does not depend on the other robots in the pass (its sums
    run over its own rows only). :meth:`respond` returns the answer already computed for the
    robot alone: its perception as a pass of one. The swarm's passes call
    :meth:`respond_all` directly (:mod:`controllers.coordination_pass`). Two
    behaviors with equal :attr:`batch_key` give the same answers, so one may answer for both.
    """

    @property
    def batch_key(self) -> Hashable:
        """What the responses depend on besides the perception (its parameters)."""
        raise NotImplementedError

    def respond_all(self, perceptions: Perceptions, at: np.ndarray | None = None) -> Answers:
        """The response of each robot ``at`` (k,) of ``perceptions`` (None: every robot), in
        order."""
        raise NotImplementedError

    def respond(self, stimulus: Stimulus) -> BehaviorOutput:
        return self.respond_all(Perceptions.of([stimulus.perception]))[0]
