"""Physical situation behavior (thesis §3.2.2.9, §3.2.4): an internal behavior that detects
stuck conditions and answers them with white noise on the final response.

Stuck: over the last ``window`` s the robot moved less than ``distance`` m while it was not
meant to stand still (not holding at a task, not at its goal). It is a *local minimum* when the
wheels were nearly still (the fields cancel) and *physically stuck* when they turned faster than
``slip_speed`` m/s at the rim meanwhile (wheels turning, robot not moving). Once stuck, for
``escape_time`` s target reaching, communication and adaptive wander are inhibited (by the state
evaluation) and noise uniform in ±``noise`` (the thesis's maximum (10, 10, 10)) is added; then
the window starts afresh.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import numpy as np

from mjswarm.types import Perception

NOT_STUCK, LOCAL_MINIMUM, PHYSICAL_STUCK = 0, 1, 2


@dataclass(frozen=True)
class Situation:
    """``stuck``: 0 free, 1 local minimum, 2 physically stuck; ``onset`` True on the tick it was
    detected; ``noise`` (3,) the white noise to add to the final force this tick."""

    stuck: int
    onset: bool
    noise: np.ndarray


class PhysicalSituation:
    """Stuck detector over a sliding window of positions and wheel speeds."""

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
    ) -> None:
        self.rng = rng
        self.window = window
        self.distance = distance
        self.slip_speed = slip_speed
        self.escape_time = escape_time
        self.noise = np.asarray(noise, dtype=float)
        self.wheel_radius = wheel_radius
        self.noise_always = noise_always
        self.reset()

    def reset(self) -> None:
        self.history: deque[tuple[float, float, float, float]] = deque()  # t, x, y, rim speed
        self.kind = NOT_STUCK
        self.until = -math.inf

    def update(self, perception: Perception, exempt: bool) -> Situation:
        """Advance one tick. ``exempt``: the robot is meant to stand still (holding or at its goal)."""
        t = perception.time
        onset = False
        if t >= self.until:
            self.kind = NOT_STUCK
        if exempt:
            self.history.clear()
        elif self.kind == NOT_STUCK:
            rim = 0.5 * float(np.abs(perception.wheel_speeds).sum()) * self.wheel_radius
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
