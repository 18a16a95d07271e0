"""One tick of coordination for k brains that share their swarm's coordination, physical
situation and wanders: the state evaluation's lines, adaptive wander's rows in one pass and
each brain's other responses under them, the coordination up to heuristic wander, heuristic
wander's rows in one pass and the final forces (:mod:`controllers.coordination`).
:class:`controllers.swarm.Swarm` runs it for every such group of brains,
:meth:`controllers.brain.Brain.step` for one brain (k = 1).

Every behavior hands the coordination its k answers as columns
(:class:`~controllers.behaviors.base.Answers`): obstacle avoidance, environment monitor and
robot separation (:data:`~controllers.coordination.PERCEIVED`) from one ``respond_all`` pass
per group of brains with equal parameters, target reaching and communication
(:data:`~controllers.coordination.GOALS`) from one ``respond_goals`` pass per group, and
adaptive wander from its rows' pass; a suppressed behavior's answers are blanked
(:func:`~controllers.coordination.raw_responses`). Per-robot responses and perceptions are
built only where something reads one.

A brain here is anything with ``behaviors`` (by name), ``mean_speed`` (m/s) and its rows
``coordination``, ``situation``, ``adaptive_wander`` and ``heuristic_wander``; a plan is
anything with ``hold``, ``target_goal`` and ``comm_goal``.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator, Mapping, Sequence
from typing import NamedTuple

import numpy as np

from controllers.behaviors.adaptive_wander import SwarmAdaptiveWander
from controllers.behaviors.base import Answers
from controllers.behaviors.heuristic_wander import SwarmHeuristicWander
from controllers.behaviors.physical_situation import SwarmSituation
from controllers.coordination import (
    GOALS,
    PERCEIVED,
    SENSED,
    A,
    Coordination,
    SwarmCoordination,
    raw_responses,
)
from mjswarm.perceptions import Perceptions
from mjswarm.types import Perception


class Lazy(Mapping):
    """A read-only mapping whose dict ``build(*args)`` makes on its first read: the per-robot
    records of a tick (activity, behavior forces) that only the recorders' sampled ticks read."""

    __slots__ = ("_build", "_args", "_dict")

    def __init__(self, build: Callable[..., dict], *args) -> None:
        self._build, self._args, self._dict = build, args, None

    def _read(self) -> dict:
        d = self._dict
        if d is None:
            d = self._dict = self._build(*self._args)
            self._build = self._args = None
        return d

    def __getitem__(self, key: str):
        return self._read()[key]

    def __iter__(self) -> Iterator[str]:
        return iter(self._read())

    def __len__(self) -> int:
        return len(self._read())

    def __repr__(self) -> str:
        return repr(self._read())


class Records:
    """The per-robot records of one coordinated pass (a :class:`Coordination`), built for
    all its robots together on the first read of any (:class:`Lazy` rows)."""

    __slots__ = ("result", "_activity", "_forces")

    def __init__(self, result: Coordination) -> None:
        self.result = result
        self._activity: list[dict[str, float]] | None = None
        self._forces: list[dict[str, np.ndarray]] | None = None

    def activity(self, j: int) -> dict[str, float]:
        """Robot ``j``'s activity (:meth:`Coordination.activity`)."""
        if self._activity is None:
            self._activity = self.result.activity()
        return self._activity[j]

    def behavior_forces(self, j: int) -> dict[str, np.ndarray]:
        """Robot ``j``'s active forces (:meth:`Coordination.behavior_forces`)."""
        if self._forces is None:
            self._forces = self.result.behavior_forces()
        return self._forces[j]


class Coordinated(NamedTuple):
    """A pass's coordinated tick, k brains: their final forces ``force`` (k, 3); the pass's
    :class:`Records`, whose ``activity(j)`` and ``behavior_forces(j)`` give brain ``j``'s
    activity of the behaviors and evaluators (name → value) and each active behavior's force
    by name (``physical_situation``: the noise added), built on first read; and their
    physical situations' ``stuck`` codes (k)."""

    force: np.ndarray
    records: Records
    stuck: list[int]


class Rows(NamedTuple):
    """The swarm-wide states a group of brains shares and each brain's row in them (k,)."""

    coordination: SwarmCoordination
    coordination_rows: np.ndarray
    situation: SwarmSituation
    situation_rows: np.ndarray
    adaptive: SwarmAdaptiveWander
    adaptive_rows: np.ndarray
    wander: SwarmHeuristicWander
    wander_rows: np.ndarray


SHARED = ("coordination", "situation", "adaptive_wander", "heuristic_wander")  # brain rows


def shared_states(brain) -> tuple:
    """The swarm-wide states of ``brain``'s rows of :data:`SHARED`, in that order."""
    return tuple(getattr(brain, name).swarm for name in SHARED)


def rows_of(brains: Sequence) -> Rows:
    """:class:`Rows` of ``brains``, which must share their swarm-wide states."""
    states = shared_states(brains[0])
    for b in brains:
        if any(x is not y for x, y in zip(shared_states(b), states, strict=True)):
            raise ValueError("brains of one coordination pass must share their swarm's states")
    parts = []
    for name, state in zip(SHARED, states, strict=True):
        parts += [state, np.array([getattr(b, name).robot for b in brains])]
    return Rows(*parts)


#: Per behavior of :data:`PERCEIVED` and :data:`GOALS`, its groups of a pass: the behavior
#: answering and the pass positions (m,) of the brains whose behavior has its parameters.
Groups = Mapping[str, Sequence[tuple[object, np.ndarray]]]


def perception_groups(brains: Sequence) -> dict[str, list[tuple[object, np.ndarray]]]:
    """:data:`Groups` of ``brains`` (a pass): each behavior of :data:`PERCEIVED` and
    :data:`GOALS` of their ``behaviors``, its brains grouped by its ``batch_key``."""
    groups: dict[tuple, tuple[object, list[int]]] = {}
    for j, brain in enumerate(brains):
        for name in (*PERCEIVED, *GOALS):
            b = brain.behaviors.get(name)
            if b is not None:
                groups.setdefault((name, b.batch_key), (b, []))[1].append(j)
    out: dict[str, list[tuple[object, np.ndarray]]] = {}
    for (name, _), (b, members) in groups.items():
        out.setdefault(name, []).append((b, np.array(members, dtype=np.intp)))
    return out


def perceived(
    groups: Groups, perceptions: Perceptions, at: np.ndarray, planned: Sequence
) -> dict[str, Answers]:
    """The answers (k rows) of the behaviors of ``groups`` to the perceptions of the pass's k
    robots, ``at`` (k,) of ``perceptions``, and their ``planned`` goals: one ``respond_all``
    (``respond_goals``) per group; a brain without the behavior answers nothing."""
    k = len(at)
    goals = {
        GOALS[0]: [p.target_goal for p in planned],
        GOALS[1]: [p.comm_goal for p in planned],
    }
    out = {}
    for name, parts in groups.items():
        answers = []
        for b, rows in parts:
            if len(rows) == k:
                where, gs = at, goals.get(name)
            else:
                where = at[rows]
                gs = [goals[name][j] for j in rows.tolist()] if name in goals else None
            answer = (
                b.respond_all(perceptions, where)
                if gs is None
                else b.respond_goals(perceptions, gs, where)
            )
            answers.append((rows, answer))
        out[name] = (
            answers[0][1]
            if len(parts) == 1 and len(parts[0][1]) == k
            else (Answers.merged(answers, k))
        )
    return out


def coordinate(
    brains: Sequence,
    planned: Sequence,
    perceptions: Sequence[Perception],
    rows: Rows,
    groups: Groups | None = None,
    at: np.ndarray | None = None,
) -> Coordinated:
    """Coordinate one tick of ``brains`` (their plans, one each) whose shared states and rows
    are ``rows`` and whose perception behaviors' groups are ``groups``
    (:func:`perception_groups`, worked out here when None): their :class:`Coordinated`, in
    order. Their perceptions are robots ``at`` (None: every robot,
    in order) of ``perceptions``, a batch (:class:`~mjswarm.perceptions.Perceptions`) or per-robot
    objects (made a batch). The physical situation must have been updated for this tick."""
    perceptions = Perceptions.of(perceptions)
    at = perceptions.rows(at)
    coordination, situation = rows.coordination, rows.situation
    hold = np.array([p.hold for p in planned], dtype=bool)
    stuck = situation.kind[rows.situation_rows]
    lines = coordination.lines(
        rows.coordination_rows, hold, stuck, situation.onset[rows.situation_rows]
    )
    suppress = lines.suppress
    columns: dict[str, Answers] = {A_NAME: _adaptive(brains, perceptions, at, rows, lines)}
    groups = perception_groups(brains) if groups is None else groups
    answers = perceived(groups, perceptions, at, planned)
    for name in (*PERCEIVED, *GOALS):
        got = answers.get(name)
        columns[name] = Answers.quiet(len(brains)) if got is None else got
    # a suppressed behavior answers nothing (the passes answered without looking)
    raw = raw_responses([columns[name] for name in SENSED], suppress[:, : len(SENSED)].T)
    goals = [(p.target_goal, p.comm_goal) for p in planned]
    request = coordination.begin(rows.coordination_rows, lines, raw, perceptions, goals, at)
    k = len(brains)
    heuristic = Answers.quiet(k)
    on = (request >= 0).nonzero()[0]
    if len(on):
        run = rows.wander_rows[on]
        afresh = request[on] == 1
        if np.count_nonzero(afresh):
            rows.wander.reset(run[afresh])
        ran = rows.wander.respond(run, perceptions, at[on])
        heuristic = ran if len(on) == k else ran.placed(on, k)
    result = coordination.end(heuristic, situation.noise[rows.situation_rows])
    return Coordinated(result.force, Records(result), stuck.tolist())


A_NAME = SENSED[A]


def _adaptive(
    brains: Sequence, perceptions: Perceptions, at: np.ndarray, rows: Rows, lines
) -> Answers:
    """Adaptive wander's answers of the pass (k; robots ``at`` (k,) of ``perceptions``): the
    rows whose reset line is raised are reset, those not suppressed answer in one pass (with
    their brains' mean speeds), the suppressed ones answer nothing."""
    suppress, reset = lines.suppress[:, A], lines.reset[:, A]
    if np.count_nonzero(reset):
        rows.adaptive.reset(rows.adaptive_rows[reset])
    k = len(brains)
    run = (~suppress).nonzero()[0]
    if not len(run):
        return Answers.quiet(k)
    answers = rows.adaptive.respond(
        rows.adaptive_rows[run],
        perceptions,
        [brains[j].mean_speed for j in run.tolist()],
        at[run],
    )
    return answers if len(run) == k else answers.placed(run, k)
