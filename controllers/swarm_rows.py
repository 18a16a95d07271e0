"""Rows of a swarm's state: what every per-robot-row structure of :mod:`controllers` shares.

A swarm-wide state (the maps, the physical situation, the wanders) keeps robot r's state in
row r of its arrays, and robot r reads it through a row view. Shared here:

- :func:`row_generators`: each row's random generator, one per robot (set later by the
  robot's brain where None);
- :class:`SwarmRow`: a row view, robot ``robot`` of ``swarm``, with its generator ``rng``;
- :func:`ring_runs` and :func:`grow_rings`: ring rows, robot r's live entries being the
  counters [head_r, tail_r) of its row (slot: counter mod capacity); growing the capacity
  (doubling) moves every robot's live entries to their slots in the wider rows.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Protocol

import numpy as np


class RowState(Protocol):
    """A swarm-wide state with one row per robot: ``robots`` rows, ``rngs`` their generators."""

    robots: int
    rngs: list[np.random.Generator | None]


def row_generators(
    rngs: Sequence[np.random.Generator | None] | None, robots: int
) -> list[np.random.Generator | None]:
    """One generator per robot (``rngs``, or None each when not given yet); ValueError when
    ``rngs`` does not have ``robots`` entries."""
    out: list[np.random.Generator | None] = list(rngs) if rngs is not None else [None] * robots
    if len(out) != robots:
        raise ValueError(f"{len(out)} generators for {robots} robots")
    return out


class SwarmRow:
    """Robot ``robot``'s view of a swarm-wide state ``swarm`` (0 ≤ robot < swarm.robots)."""

    def __init__(self, swarm: RowState, robot: int) -> None:
        if not 0 <= robot < swarm.robots:
            raise ValueError(f"robot {robot} not in 0..{swarm.robots - 1}")
        self.swarm = swarm
        self.robot = robot

    @property
    def rng(self) -> np.random.Generator | None:
        """The robot's generator (its row's draws come from it alone)."""
        return self.swarm.rngs[self.robot]

    @rng.setter
    def rng(self, rng: np.random.Generator) -> None:
        self.swarm.rngs[self.robot] = rng


def ring_runs(start: np.ndarray, length: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Every robot r's counters start[r] … start[r] + length[r] − 1: robots (k,) and counters
    (k,), robot by robot."""
    length = np.asarray(length)
    who = np.arange(len(length)).repeat(length)
    skip = length.cumsum() - length  # where each robot's run starts in the result
    return who, (start - skip).repeat(length) + np.arange(len(who))


def ring_capacity(capacity: int, need: int) -> int:
    """``capacity`` doubled until it holds ``need`` entries (``capacity`` when it does)."""
    while need > capacity:
        capacity *= 2
    return capacity


def grow_rings(
    rings: Sequence[np.ndarray], head: np.ndarray, tail: np.ndarray, capacity: int
) -> list[np.ndarray]:
    """``rings`` (each (n, old capacity, …)) widened to (n, ``capacity``, …), same dtypes,
    with every robot's live entries (counters [head, tail), (n,) each) moved to their slots
    (counter mod capacity); the other slots are left unset."""
    who, ctr = ring_runs(head, tail - head)
    out = []
    for old in rings:
        new = np.empty((old.shape[0], capacity, *old.shape[2:]), dtype=old.dtype)
        new[who, ctr % capacity] = old[who, ctr % old.shape[1]]
        out.append(new)
    return out
