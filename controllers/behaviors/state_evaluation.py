"""State evaluation behavior (thesis §3.2.2.8): the internal behavior that drives the suppress,
inhibit and reset buses from the robot's state, for many robots at once.

- Holding at a task (executing or waiting for partners): target reaching, communication and both
  wanders are suppressed (§3.2.2.6: communication is active "except when executing a task").
- Stuck (physical situation, §3.2.4): target reaching, communication and adaptive wander are
  inhibited; on the tick it is detected both wanders are reset (a fresh wander direction/point).
  In a goal minimum (no progress towards the goal) only target reaching and communication are
  inhibited, so the robot wanders away as a free robot would.
- When a hold ends both wanders are reset (a wander starts afresh, §3.2.3.4).
- Behaviors the scenario disables are always inhibited.

The lines of k robots are (k, 7) boolean arrays, one column per behavior of :data:`UNITS`
(one robot is k = 1).
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import NamedTuple

import numpy as np

from controllers.behaviors.physical_situation import GOAL_MINIMUM, NOT_STUCK

OBSTACLE, MONITOR, SEPARATION = "obstacle_avoidance", "environment_monitor", "robot_separation"
TARGET, COMMUNICATION = "target_reaching", "communication"
ADAPTIVE, HEURISTIC = "adaptive_wander", "heuristic_wander"
#: The behavior units of a brain, in the order of their columns (and of a tick's activity).
UNITS = (OBSTACLE, MONITOR, SEPARATION, TARGET, COMMUNICATION, ADAPTIVE, HEURISTIC)
COLUMN = {name: j for j, name in enumerate(UNITS)}

GOAL_AND_WANDER = (TARGET, COMMUNICATION, ADAPTIVE, HEURISTIC)
STUCK_INHIBITS = (TARGET, COMMUNICATION, ADAPTIVE)
GOALS = (TARGET, COMMUNICATION)
WANDERS = (ADAPTIVE, HEURISTIC)


def unit_mask(names: Iterable[str]) -> np.ndarray:
    """(7,) bool: True in the columns of the behaviors ``names``."""
    mask = np.zeros(len(UNITS), dtype=bool)
    for name in names:
        mask[COLUMN[name]] = True
    return mask


_HOLD = unit_mask(GOAL_AND_WANDER)
_STUCK = unit_mask(STUCK_INHIBITS)
_GOALS = unit_mask(GOALS)
_WANDERS = unit_mask(WANDERS)


class Lines(NamedTuple):
    """The bus lines of k robots for one tick: ``suppress``, ``inhibit`` and ``reset``, each
    (k, 7) bool (True: the line of that behavior, column of :data:`UNITS`, is raised)."""

    suppress: np.ndarray
    inhibit: np.ndarray
    reset: np.ndarray

    def names(self, line: str, robot: int = 0) -> frozenset[str]:
        """The behaviors whose ``line`` ("suppress", "inhibit", "reset") is raised for the
        pass's robot ``robot``."""
        row = getattr(self, line)[robot].tolist()
        return frozenset(n for n, on in zip(UNITS, row, strict=True) if on)


def bus_lines(
    hold: np.ndarray,
    stuck: np.ndarray,
    onset: np.ndarray,
    was_holding: np.ndarray,
    disabled: np.ndarray,
) -> Lines:
    """The lines of k robots: ``hold`` (k,) bool holding at a task, ``stuck`` (k,) the physical
    situation's codes and ``onset`` (k,) bool whether it was detected this tick,
    ``was_holding`` (k,) bool whether each held the tick before, ``disabled`` (7,) bool the
    behaviors the scenario disables."""
    hold = np.asarray(hold, dtype=bool)
    goal_minimum = stuck == GOAL_MINIMUM
    other = (stuck != NOT_STUCK) & ~goal_minimum
    suppress = hold[:, None] & _HOLD
    inhibit = disabled | (goal_minimum[:, None] & _GOALS) | (other[:, None] & _STUCK)
    reset = (onset | (was_holding & ~hold))[:, None] & _WANDERS
    return Lines(suppress, inhibit, reset)
