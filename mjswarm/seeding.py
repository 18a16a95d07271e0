"""Randomness is passed in, never global: one ``SeedSequence(seed)`` spawns a stream per use.

Stream order is fixed (append new names at the end, never reorder) so that a seed keeps
giving the same run as the project grows.
"""

from __future__ import annotations

import numpy as np

_STREAMS = (
    "terrain",
    "obstacles",
    "deploy",
    "tasks",
    "comms",
    "sensors",
    "brains",
    "planners",
    "faults",
    "clocks",
)


class SeedStreams:
    """Named, independent random streams derived from one integer seed."""

    def __init__(self, seed: int) -> None:
        self.seed = seed
        self._children = dict(
            zip(_STREAMS, np.random.SeedSequence(seed).spawn(len(_STREAMS)), strict=True)
        )

    def generator(self, name: str) -> np.random.Generator:
        """A fresh generator for stream ``name`` (same seed → same numbers)."""
        return np.random.default_rng(self._children[name])

    def per_robot(self, name: str, count: int) -> list[np.random.Generator]:
        """``count`` independent generators for stream ``name``, one per robot."""
        return [np.random.default_rng(s) for s in self._children[name].spawn(count)]
