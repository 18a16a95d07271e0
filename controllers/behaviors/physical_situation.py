"""Physical situation behavior (thesis §3.2.2.9, §3.2.4) of a whole swarm: the internal
behavior that detects stuck conditions and answers them with white noise on the final
response, as arrays with one row per robot.

Stuck: over the last ``window`` s the robot moved less than ``distance`` m while it was not
meant to stand still (not holding at a task, not at its goal). It is a *local minimum* when the
wheels were nearly still (the fields cancel) and *physically stuck* when they turned faster than
``slip_speed`` m/s at the rim meanwhile (wheels turning, robot not moving). Once stuck, for
``escape_time`` s target reaching, communication and adaptive wander are inhibited (by the state
evaluation) and noise uniform in ±``noise`` (the thesis's maximum (10, 10, 10)) is added; then
the window starts afresh.

Goal minimum (our addition for the "local minima detection" of §3.2.2.9, thesis-notes): while
the robot pursues a goal whose field reaches it, its best distance to the goal has not improved
by ``progress_distance`` m for ``progress_window`` s — it circles in a concave obstacle, say,
where the position check above never fires because it keeps moving. For
``progress_escape_time`` s target reaching and communication are inhibited, so the robot
wanders (adaptive or heuristic) as a free robot would, and the noise is added.

Arrays: :class:`SwarmSituation` holds the detector of n robots. Each robot's window is its
row of (n, capacity) rings (time s, x and y m, mean rim speed m/s; live entries are the
counters [head, tail) of the row, slot counter mod capacity, which doubles when a robot needs
more); its goal watch is (n, 2) goals with (n,) best distances and their times; its escape is
(n,) kinds and end times. :meth:`SwarmSituation.update` advances all the given robots by one
tick in one pass; each robot reads its row's verdict (:class:`SituationRow`). One robot is a
swarm of n = 1. The noise is drawn from each robot's own generator, one draw per noisy tick.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from controllers.swarm_rows import SwarmRow, grow_rings, ring_capacity, row_generators
from mjswarm.perceptions import Perceptions
from mjswarm.types import Perception

NOT_STUCK, LOCAL_MINIMUM, PHYSICAL_STUCK, GOAL_MINIMUM = 0, 1, 2, 3
_HYPOT_MARGIN = 1e-12  # m: a distance this near the threshold is recomputed with math.hypot
_NO_SLIP = np.zeros(0)  # m/s: the rim speeds of no stuck robot (never written)
_NO_SLIP.flags.writeable = False


@dataclass(frozen=True)
class Situation:
    """One robot's verdict: ``stuck`` 0 free, 1 local minimum, 2 physically stuck, 3 goal
    minimum; ``onset`` True on the tick it was detected; ``noise`` (3,) the white noise to add
    to the final force this tick (read-only use: a row of the swarm's noise of this tick)."""

    stuck: int
    onset: bool
    noise: np.ndarray


class SwarmSituation:
    """Stuck detector and goal-progress watch (``progress_window`` 0 turns it off) of
    ``robots`` robots (see the module docstring). Times in s, distances in m, speeds in m/s,
    ``wheel_radius`` in m. ``rngs``: each robot's noise generator (set later through
    :attr:`SituationRow.rng` when None)."""

    name = "physical_situation"

    def __init__(
        self,
        robots: int,
        window: float,
        distance: float,
        slip_speed: float,
        escape_time: float,
        noise: tuple[float, float, float],
        wheel_radius: float,
        noise_always: bool = False,
        progress_window: float = 0.0,
        progress_distance: float = 1.0,
        progress_escape_time: float = 20.0,
        rngs: Sequence[np.random.Generator | None] | None = None,
        capacity: int = 64,
    ) -> None:
        self.robots = n = int(robots)
        self.window = window
        self.distance = distance
        self.slip_speed = slip_speed
        self.escape_time = escape_time
        self.noise_max = np.asarray(noise, dtype=float)
        self.wheel_radius = wheel_radius
        self.noise_always = noise_always
        self.progress_window = progress_window
        self.progress_distance = progress_distance
        self.progress_escape_time = progress_escape_time
        self.rngs = row_generators(rngs, n)
        self._cap = int(capacity)
        self._t = np.empty((n, self._cap))  # s
        self._x = np.empty((n, self._cap))  # m
        self._y = np.empty((n, self._cap))  # m
        self._rim = np.empty((n, self._cap))  # m/s, mean rim speed of the two wheels
        self._head = np.zeros(n, dtype=np.int64)  # first live entry (a counter)
        self._tail = np.zeros(n, dtype=np.int64)  # one past the last
        self._goal = np.zeros((n, 2))  # m, the goal watched (where _watching)
        self._watching = np.zeros(n, dtype=bool)
        self._best = np.full(n, math.inf)  # m, best distance to the goal
        self._best_time = np.full(n, -math.inf)  # s, when it was reached
        self.kind = np.zeros(n, dtype=np.int64)  # the verdict (NOT_STUCK …)
        self.until = np.full(n, -math.inf)  # s, end of the escape
        self.onset = np.zeros(n, dtype=bool)  # detected on the last update
        self.noise = np.zeros((n, 3))  # this tick's noise (a fresh array each update)

    def row(self, robot: int) -> SituationRow:
        """Robot ``robot``'s view."""
        return SituationRow(self, robot)

    def window_entries(self, robot: int) -> int:
        """Number of entries in robot ``robot``'s position window."""
        return self._tail.item(robot) - self._head.item(robot)

    def update_from(
        self,
        perceptions: Perceptions,
        at: np.ndarray,
        exempt: Sequence[bool],
        goals: Sequence[np.ndarray | None],
        rows: np.ndarray,
    ) -> None:
        """:meth:`update` of robots ``rows`` (k,) from their perceptions, robots ``at`` (k,)
        of ``perceptions``; ``goals[i]`` (3,) m or None."""
        k = len(at)
        goal = np.empty((k, 2))
        goal.fill(np.nan)
        for i, g in enumerate(goals):
            if g is not None:
                goal[i] = g[:2]
        self.update(
            perceptions.time,
            rows,
            perceptions.position[at, :2],
            perceptions.wheel_speeds[at],
            np.asarray(exempt, dtype=bool).reshape(k),
            goal,
        )

    def update(
        self,
        time: float,
        rows: np.ndarray,
        positions: np.ndarray,
        wheel_speeds: np.ndarray,
        exempt: np.ndarray,
        goals: np.ndarray,
    ) -> None:
        """Advance robots ``rows`` (k,) one tick at ``time`` s: ``positions`` (k, 2) m,
        ``wheel_speeds`` (k, 2) rad/s, ``exempt`` (k,) the robot is meant to stand still
        (holding or at its goal), ``goals`` (k, 2) m the goal it pursues while that goal's
        field reaches it (NaN where none). Their verdicts are then :attr:`kind`,
        :attr:`onset` and :attr:`noise` (a fresh (n, 3) array) at their rows."""
        rows = np.asarray(rows, dtype=np.int64)
        t = float(time)
        kind = self.kind[rows]
        until = self.until[rows]
        kind[t >= until] = NOT_STUCK
        free = ~exempt & (kind == NOT_STUCK)
        forget = exempt | free  # goal watch dropped (the watched ones keep it, below)
        clear = exempt.copy()  # window emptied
        fired = np.zeros(len(rows), dtype=bool)
        if self.progress_window > 0:
            watched = free & ~np.isnan(goals[:, 0])
            if np.count_nonzero(watched):
                forget &= ~watched
                fired[watched] = self._progress(
                    t, rows[watched], positions[watched], goals[watched]
                )
                if np.count_nonzero(fired):
                    kind[fired] = GOAL_MINIMUM
                    until[fired] = t + self.progress_escape_time
                    clear |= fired
                    forget |= fired
        onset = fired.copy()
        self._forget(rows[forget])
        self._clear(rows[clear])
        windowed = free & ~fired
        if np.count_nonzero(windowed):
            stuck, slip = self._window(
                t, rows[windowed], positions[windowed], wheel_speeds[windowed]
            )
            idx = windowed.nonzero()[0][stuck]
            if len(idx):
                kind[idx] = np.where(slip > self.slip_speed, PHYSICAL_STUCK, LOCAL_MINIMUM)
                until[idx] = t + self.escape_time
                onset[idx] = True
                self._clear(rows[idx])
        self.kind[rows] = kind
        self.until[rows] = until
        self.onset[rows] = onset
        noise = self.noise.copy()
        noise[rows] = 0.0
        noisy = rows if self.noise_always else rows[kind != NOT_STUCK]
        if len(noisy) and np.count_nonzero(self.noise_max):
            # rng.uniform(−max, max) as numpy computes it, low + (high − low)·U[0, 1), bit
            # for bit, without its argument checks (~17 µs a call)
            low, span = -self.noise_max, 2.0 * self.noise_max
            for r in noisy.tolist():
                noise[r] = low + span * self.rngs[r].random(low.shape)
        self.noise = noise

    def _forget(self, rows: np.ndarray) -> None:
        self._watching[rows] = False
        self._best[rows] = math.inf
        self._best_time[rows] = -math.inf

    def _clear(self, rows: np.ndarray) -> None:
        self._head[rows] = self._tail[rows]

    def _progress(
        self, t: float, rows: np.ndarray, positions: np.ndarray, goals: np.ndarray
    ) -> np.ndarray:
        """Track each robot's best distance to its goal (a new or moved goal starts afresh);
        True (k,) where it has not improved by ``progress_distance`` m for
        ``progress_window`` s (a local minimum of the goal field)."""
        old = self._goal[rows]
        mx, my = goals[:, 0] - old[:, 0], goals[:, 1] - old[:, 1]
        fresh = ~self._watching[rows] | (np.sqrt(mx * mx + my * my) > 1e-6)
        self._forget(rows[fresh])
        self._goal[rows[fresh]] = goals[fresh]
        self._watching[rows] = True
        best, best_time = self._best[rows], self._best_time[rows]
        dx, dy = goals[:, 0] - positions[:, 0], goals[:, 1] - positions[:, 1]
        d = np.sqrt(dx * dx + dy * dy)  # m, bit for bit vector_length of the 2-vector
        better = (d < best - self.progress_distance) | (best_time == -math.inf)
        self._best[rows] = np.where(better, np.minimum(d, best), best)
        self._best_time[rows] = np.where(better, t, best_time)
        return ~better & (t - best_time >= self.progress_window - 1e-9)

    def _grow(self, need: int) -> None:
        """Ring rows of at least ``need`` entries (doubling), the live entries moved along."""
        cap = ring_capacity(self._cap, need)
        if cap != self._cap:
            rings = (self._t, self._x, self._y, self._rim)
            self._t, self._x, self._y, self._rim = grow_rings(rings, self._head, self._tail, cap)
            self._cap = cap

    def _window(
        self, t: float, rows: np.ndarray, positions: np.ndarray, wheel_speeds: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """Add this tick to the robots' windows, drop what fell out of ``window`` s (each keeps
        its newest entry at least that old) and test the full ones: stuck (k,) where the robot
        moved less than ``distance`` m since the window's first entry, and for those (in
        order) the mean rim speed over the window (m/s, summed oldest first)."""
        rim = 0.5 * (np.abs(wheel_speeds[:, 0]) + np.abs(wheel_speeds[:, 1])) * self.wheel_radius
        x, y = positions[:, 0], positions[:, 1]
        self._grow(int((self._tail[rows] - self._head[rows]).max()) + 1)
        cap = self._cap
        slot = self._tail[rows] % cap
        self._t[rows, slot], self._x[rows, slot], self._y[rows, slot] = t, x, y
        self._rim[rows, slot] = rim
        self._tail[rows] += 1
        cutoff = t - self.window + 1e-9
        moving = rows
        while len(moving):  # pop while the second entry is old enough (usually once or never)
            head = self._head[moving]
            pop = (self._tail[moving] - head >= 2) & (self._t[moving, (head + 1) % cap] <= cutoff)
            moving = moving[pop]
            self._head[moving] += 1
        first = self._head[rows] % cap
        full = self._t[rows, first] <= cutoff
        stuck = np.zeros(len(rows), dtype=bool)
        slip = _NO_SLIP
        if np.count_nonzero(full):
            f, r0 = full.nonzero()[0], first[full]
            rf = rows[full]
            ex, ey = x[f] - self._x[rf, r0], y[f] - self._y[rf, r0]
            moved = np.hypot(ex, ey)
            for j in (np.abs(moved - self.distance) <= _HYPOT_MARGIN).nonzero()[0].tolist():
                moved[j] = math.hypot(ex.item(j), ey.item(j))  # the threshold's own rounding
            stuck[f] = moved < self.distance
            if np.count_nonzero(stuck):
                slip = np.array([self._window_mean_rim(r) for r in rows[stuck].tolist()])
        return stuck, slip

    def _window_mean_rim(self, robot: int) -> float:
        """Mean rim speed (m/s) over robot ``robot``'s window, summed oldest first."""
        head, tail = self._head.item(robot), self._tail.item(robot)
        values = self._rim[robot, np.arange(head, tail) % self._cap].tolist()
        return sum(values) / len(values)


class SituationRow(SwarmRow):
    """One robot's view of a :class:`SwarmSituation`: its verdict after each update and its
    noise generator ``rng``."""

    swarm: SwarmSituation

    @property
    def stuck(self) -> int:
        """The verdict's stuck code as of the last update (NOT_STUCK before any)."""
        return self.swarm.kind.item(self.robot)

    def verdict(self) -> Situation:
        """The robot's verdict of the last update."""
        s, r = self.swarm, self.robot
        return Situation(s.kind.item(r), s.onset.item(r), s.noise[r])

    def update(
        self, perception: Perception, exempt: bool, goal: np.ndarray | None = None
    ) -> Situation:
        """:meth:`SwarmSituation.update` of this robot alone (a pass of one); its verdict.
        ``goal`` (3,) m or None."""
        one = np.array([self.robot])
        self.swarm.update_from(Perceptions.of([perception]), _ONE, (exempt,), (goal,), one)
        return self.verdict()


_ONE = np.zeros(1, dtype=np.intp)  # the robot of a batch of one
