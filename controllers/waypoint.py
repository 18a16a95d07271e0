"""A simple built-in controller: drive through a list of waypoints, then stop.

It uses the same Perception → wheel command interface as the behavior-based brain, so the
simulation loop and the physics can be tested on their own.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from controllers.lowlevel import twist_towards, wheels_from_twist
from mjswarm.types import ControlOutput, DiffDriveParams, Perception, WheelCommand


class WaypointController:
    """Drives at ``speed`` m/s (default: the robot's maximum) through ``waypoints`` (x, y) m,
    each reached within ``tolerance`` m; slows down over the last ``slow_radius`` m."""

    def __init__(
        self,
        waypoints: Sequence[tuple[float, float]],
        drive: DiffDriveParams,
        tolerance: float = 0.5,
        speed: float | None = None,
        slow_radius: float = 2.0,
    ) -> None:
        self.waypoints = [np.asarray(w, dtype=float) for w in waypoints]
        self.drive = drive
        self.tolerance = tolerance
        self.speed = drive.max_speed if speed is None else speed
        self.slow_radius = slow_radius
        self.index = 0

    def step(self, perception: Perception, inbox: Sequence = ()) -> ControlOutput:
        while self.index < len(self.waypoints):
            delta = self.waypoints[self.index] - perception.position[:2]
            if np.linalg.norm(delta) > self.tolerance:
                break
            self.index += 1
        if self.index >= len(self.waypoints):
            return ControlOutput(WheelCommand(0.0, 0.0), activity={"waypoint": float(self.index)})
        dist = float(np.linalg.norm(delta))
        last = self.index == len(self.waypoints) - 1
        speed = self.speed * (min(1.0, dist / self.slow_radius) if last else 1.0)
        direction = np.array([delta[0], delta[1], 0.0])
        v, omega = twist_towards(direction, speed, perception, self.drive)
        return ControlOutput(
            wheels_from_twist(v, omega, self.drive),
            force=direction,
            activity={"waypoint": float(self.index)},
        )
