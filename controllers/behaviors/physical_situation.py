"""Physical situation behavior (thesis §3.2.2.9, §3.2.4): an internal behavior that detects
stuck conditions and answers them with white noise on the final response.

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
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import numpy as np

from controllers.fields import vector_length
from mjswarm.types import Perception

NOT_STUCK, LOCAL_MINIMUM, PHYSICAL_STUCK, GOAL_MINIMUM = 0, 1, 2, 3


@dataclass(frozen=True)
class Situation:
    """``stuck``: 0 free, 1 local minimum, 2 physically stuck, 3 goal minimum; ``onset`` True on
    the tick it was detected; ``noise`` (3,) the white noise to add to the final force this
    tick."""

    stuck: int
    onset: bool
    noise: np.ndarray


class PhysicalSituation:
    """Stuck detector over a sliding window of positions and wheel speeds, and goal-progress
    watch (``progress_window`` 0 turns it off). Times in s, distances in m."""

    name = "physical_situation"

    def __init__(
        self,
        rng: np.random.Generator,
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
    ) -> None:
        self.rng = rng
        self.window = window
        self.distance = distance
        self.slip_speed = slip_speed
        self.escape_time = escape_time
        self.noise = np.asarray(noise, dtype=float)
        self.wheel_radius = wheel_radius
        self.noise_always = noise_always
        self.progress_window = progress_window
        self.progress_distance = progress_distance
        self.progress_escape_time = progress_escape_time
        self.reset()

    def reset(self) -> None:
        self.history: deque[tuple[float, float, float, float]] = deque()  # t, x, y, rim speed
        self.kind = NOT_STUCK
        self.until = -math.inf
        self._forget_goal()

    def _forget_goal(self) -> None:
        self.goal: np.ndarray | None = None
        self.best = math.inf
        self.best_time = -math.inf

    def _progress(self, t: float, position: np.ndarray, goal: np.ndarray | None) -> bool:
        """Track the best distance to ``goal``; True when it has not improved by
        ``progress_distance`` m for ``progress_window`` s (a local minimum of the goal field)."""
        if goal is None or self.progress_window <= 0:
            self._forget_goal()
            return False
        g = np.asarray(goal, dtype=float)
        moved = self.goal is not None and vector_length(g[:2] - self.goal[:2]) > 1e-6
        if self.goal is None or moved:
            self._forget_goal()
            self.goal = g.copy()
        d = vector_length(g[:2] - position[:2])
        if d < self.best - self.progress_distance or self.best_time == -math.inf:
            self.best = min(d, self.best)
            self.best_time = t
            return False
        return t - self.best_time >= self.progress_window - 1e-9

    def update(
        self, perception: Perception, exempt: bool, goal: np.ndarray | None = None
    ) -> Situation:
        """Advance one tick. ``exempt``: the robot is meant to stand still (holding or at its goal);
        ``goal`` (3,) m: the goal it pursues while that goal's field reaches it (None otherwise)."""
        t = perception.time
        onset = False
        if t >= self.until:
            self.kind = NOT_STUCK
        if exempt:
            self.history.clear()
            self._forget_goal()
        elif self.kind == NOT_STUCK and self._progress(t, perception.position, goal):
            self.kind = GOAL_MINIMUM
            self.until = t + self.progress_escape_time
            onset = True
            self.history.clear()
            self._forget_goal()
        elif self.kind == NOT_STUCK:
            left, right = perception.wheel_speeds.tolist()
            rim = 0.5 * (abs(left) + abs(right)) * self.wheel_radius  # mean rim speed, m/s
            x, y = float(perception.position[0]), float(perception.position[1])
            h = self.history
            h.append((t, x, y, rim))
            while len(h) >= 2 and h[1][0] <= t - self.window + 1e-9:
                h.popleft()
            if h[0][0] <= t - self.window + 1e-9:
                moved = math.hypot(x - h[0][1], y - h[0][2])
                if moved < self.distance:
                    slip = sum(e[3] for e in h) / len(h)
                    self.kind = PHYSICAL_STUCK if slip > self.slip_speed else LOCAL_MINIMUM
                    self.until = t + self.escape_time
                    onset = True
                    h.clear()
        noisy = self.kind != NOT_STUCK or self.noise_always
        noise = (
            self.rng.uniform(-self.noise, self.noise)
            if noisy and np.any(self.noise)
            else np.zeros(3)
        )
        return Situation(self.kind, onset, noise)
