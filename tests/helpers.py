"""Small builders shared by the physics tests."""

from __future__ import annotations

import numpy as np

from mjswarm.scenario import default_scenario
from mjswarm.sim import Simulation
from mjswarm.types import ControlOutput, WheelCommand


class ConstantWheels:
    """A controller that holds fixed wheel speeds (rad/s)."""

    def __init__(self, left: float, right: float) -> None:
        self.cmd = WheelCommand(left, right)

    def step(self, perception, inbox=()):
        return ControlOutput(self.cmd)


def one_robot(overrides=(), controller=None) -> Simulation:
    """One robot at the region centre facing +x on flat ground, no walls."""
    base = [
        "swarm.count=1",
        "swarm.start_yaw=0.0",
        "world.obstacles.walls=false",
        "run.duration=10",
    ]
    scenario = default_scenario(base + list(overrides))
    factory = None if controller is None else (lambda i, s, d, r: controller)
    return Simulation(scenario, controller_factory=factory)


def speeds(sim: Simulation) -> tuple[np.ndarray, np.ndarray]:
    """Planar speed (m/s) and yaw rate (rad/s) per recorded interval, robot 0."""
    t, poses = sim.trajectory_array()
    p = poses[:, 0]
    dt = np.diff(t)
    v = np.linalg.norm(np.diff(p[:, :2], axis=0), axis=1) / dt
    w = np.diff(np.unwrap(p[:, 3])) / dt
    return v, w
