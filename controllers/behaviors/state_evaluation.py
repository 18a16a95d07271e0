"""State evaluation behavior (thesis §3.2.2.8): the internal behavior that drives the suppress,
inhibit and reset buses from the robot's state.

- Holding at a task (executing or waiting for partners): target reaching, communication and both
  wanders are suppressed (§3.2.2.6: communication is active "except when executing a task").
- Stuck (physical situation, §3.2.4): target reaching, communication and adaptive wander are
  inhibited; on the tick it is detected both wanders are reset (a fresh wander direction/point).
  In a goal minimum (no progress towards the goal) only target reaching and communication are
  inhibited, so the robot wanders away as a free robot would.
- When a hold ends both wanders are reset (a wander starts afresh, §3.2.3.4).
- Behaviors the scenario disables are always inhibited.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

from controllers.behaviors.physical_situation import GOAL_MINIMUM, NOT_STUCK, Situation

GOAL_AND_WANDER = ("target_reaching", "communication", "adaptive_wander", "heuristic_wander")
STUCK_INHIBITS = ("target_reaching", "communication", "adaptive_wander")
GOALS = ("target_reaching", "communication")
WANDERS = ("adaptive_wander", "heuristic_wander")


@dataclass(frozen=True)
class Buses:
    """Names of the behaviors whose suppress, inhibit and reset lines are raised this tick."""

    suppress: frozenset[str] = frozenset()
    inhibit: frozenset[str] = frozenset()
    reset: frozenset[str] = frozenset()


class StateEvaluation:
    """Raises bus lines from the hold flag, the physical situation and the disabled set."""

    name = "state_evaluation"

    def __init__(self, disabled: Iterable[str] = ()) -> None:
        self.disabled = frozenset(disabled)
        self.was_holding = False
        self._buses: dict[tuple[bool, int, bool], Buses] = {}

    def evaluate(self, hold: bool, situation: Situation) -> Buses:
        """The bus lines for this tick."""
        stuck = situation.stuck
        kind = 0 if stuck == NOT_STUCK else 1 if stuck == GOAL_MINIMUM else 2
        reset = bool(situation.onset or (self.was_holding and not hold))
        self.was_holding = hold
        key = (hold, kind, reset)
        buses = self._buses.get(key)
        if buses is None:  # a handful of combinations: built once each
            buses = self._buses[key] = self._lines(hold, situation, reset)
        return buses

    def _lines(self, hold: bool, situation: Situation, reset_wanders: bool) -> Buses:
        suppress = set(GOAL_AND_WANDER) if hold else set()
        inhibit = set(self.disabled)
        reset: set[str] = set()
        if situation.stuck == GOAL_MINIMUM:
            inhibit.update(GOALS)
        elif situation.stuck != NOT_STUCK:
            inhibit.update(STUCK_INHIBITS)
        if reset_wanders:
            reset.update(WANDERS)
        return Buses(frozenset(suppress), frozenset(inhibit), frozenset(reset))
