"""Every robot's sensor noise, N(0, 1) draws of its own generator, served as arrays.

The sensors draw only standard normal values from a robot's stream (primary-sensor ranges,
obstacle-ray ranges, obstacle-hit distances, thesis §5.5), and numpy's ``Generator`` gives
the same values for ``standard_normal(a)`` then ``standard_normal(b)`` as for
``standard_normal(a + b)``: each value is one ziggurat draw from the bit generator, in
order, with nothing carried between calls. So a robot's stream is one sequence of values
however it is cut, and ``NormalStreams`` draws it in blocks (one ``standard_normal`` call per
robot every ``block`` values) and serves a tick's draws of all robots by array indexing.
Each robot gets the same values in the same order as with one call per draw; only its
generator runs ahead of what has been used (no one else draws from it).

Measured in the bench world (200 robots): two ``standard_normal`` calls per robot-tick cost
~1.2 µs (0.74 for the 32 ray ranges, 0.47 for a few hit distances); a block of 1,024 values
~0.27 µs per 32.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

BLOCK = 1024  # values drawn per robot at a time: ~25 ticks of a 32-ray fan; 8 KB a robot


class NormalStreams:
    """Each robot's standard normal values (unitless), from its generator in ``rngs`` (one per
    robot), in the order they are taken."""

    def __init__(self, rngs: Sequence[np.random.Generator], block: int = BLOCK) -> None:
        if block < 1:
            raise ValueError(f"expected block >= 1 value, got {block}")
        self.rngs = list(rngs)
        self.block = int(block)
        n = len(self.rngs)
        self._values = np.zeros((n, self.block))  # drawn, row by robot
        self._next = np.full(n, self.block)  # per robot: column of its next unused value
        self._generated = np.zeros(n, dtype=np.int64)  # per robot: values drawn so far

    @property
    def drawn(self) -> np.ndarray:
        """(n,) how many values each robot has taken."""
        return self._generated - (self.block - self._next)

    def rows(self, robots: np.ndarray, k: int) -> np.ndarray:
        """(len(robots), k): the next ``k`` values of each robot in ``robots`` (distinct ids)."""
        robots = np.asarray(robots, dtype=np.intp)
        if len(robots) == 0 or k == 0:
            return np.zeros((len(robots), k))
        nxt = self._next[robots]
        if nxt.max() + k > self.block:
            nxt = self._refill(robots, nxt + k)
        flat = robots * self.block + nxt  # each row's first value in the flat buffer
        out = self._values.ravel()[flat[:, None] + np.arange(k)]
        self._next[robots] = nxt + k
        return out

    def take(self, robots: np.ndarray, counts: np.ndarray) -> np.ndarray:
        """The next ``counts[j]`` values of robot ``robots[j]`` (distinct ids), concatenated in
        the order of ``robots``: (sum(counts),)."""
        robots = np.asarray(robots, dtype=np.intp)
        counts = np.asarray(counts, dtype=np.intp)
        if len(robots) == 0:
            return np.zeros(0)
        nxt = self._next[robots]
        if (nxt + counts).max() > self.block:
            nxt = self._refill(robots, nxt + counts)
        ends = counts.cumsum()  # where each robot's values end in the output
        flat = robots * self.block + nxt - (ends - counts)
        out = self._values.ravel()[flat.repeat(counts) + np.arange(int(ends[-1]))]
        self._next[robots] = nxt + counts
        return out

    def _refill(self, robots: np.ndarray, upto: np.ndarray) -> np.ndarray:
        """Refill the rows of ``robots`` whose next values would run past the block (``upto``
        (len(robots),): the column after the last value wanted): their unused values move to
        the front, followed by newly drawn ones (every row widened when one take needs more
        than a block). Returns the robots' next columns now."""
        short = (upto > self.block).nonzero()[0]
        need = int((upto - self._next[robots])[short].max())
        if need > self.block:
            self._widen(2 * need)
            return self._next[robots]
        values, width = self._values, self.block
        for i in robots[short].tolist():
            start = int(self._next[i])
            left = width - start
            values[i, :left] = values[i, start:]
            values[i, left:] = self.rngs[i].standard_normal(width - left)
            self._next[i] = 0
            self._generated[i] += width - left
        return self._next[robots]

    def _widen(self, width: int) -> None:
        """Rows of ``width`` values; each robot's unused values kept at the front."""
        wider = np.zeros((len(self.rngs), width))
        for i in range(len(self.rngs)):
            start = int(self._next[i])
            left = self.block - start
            wider[i, :left] = self._values[i, start:]
            wider[i, left:] = self.rngs[i].standard_normal(width - left)
            self._generated[i] += width - left
        self._values, self.block = wider, width
        self._next[:] = 0
