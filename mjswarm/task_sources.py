"""The task sources in the world: where tasks are put (an obstacle-free point on the terrain,
``TASK_HEIGHT`` m above it) and what the primary sensors are shown of them
(``task_source_view``), plus how many markers the task specs need (``leaf_count``).

Positions (x, y, z) in m.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from mjswarm.scenario import TaskSpec
from mjswarm.sensors import TaskSourceView
from mjswarm.task_tree import TaskSource
from mjswarm.types import TargetDetection
from mjswarm.world import obstacles as obstacle_lib
from mjswarm.world.arena import World

TASK_HEIGHT = 0.3  # m: task sources sit this high above the terrain (what the primary sensor sees)


def leaf_count(specs: Sequence[TaskSpec]) -> int:
    """How many leaf (sub)tasks the task specs deploy at once (markers needed to show them)."""
    return sum(s.count * (1 if not s.subtasks else leaf_count(s.subtasks)) for s in specs)


def free_point(world: World, size: float, rng: np.random.Generator) -> np.ndarray:
    """A uniform random obstacle-free point on the terrain of the ``size`` m square region
    (x, y, z) m, z at marker height; RuntimeError when 10,000 tries find none."""
    prims = [p for p in world.obstacles]
    for _ in range(10_000):
        xy = rng.uniform(1.0, size - 1.0, size=2)
        if not prims or not obstacle_lib.occupied(prims, xy[None], margin=1.5)[0]:
            return np.array([xy[0], xy[1], float(world.terrain.height(xy[0], xy[1])) + TASK_HEIGHT])
    raise RuntimeError("no obstacle-free point found for a task")


def task_source_view(sources: Sequence[TaskSource]) -> TaskSourceView:
    """The TaskSourceView of ``sources`` (``TaskManager.sources()``): positions (k, 3) m and
    detection templates (distance 0)."""
    if not sources:
        return TaskSourceView(np.zeros((0, 3)), ())
    positions = np.array([s.position for s in sources], dtype=float)
    positions.flags.writeable = False  # shared by every tick until the tasks change
    dets = tuple(
        TargetDetection(
            s.task_id,
            s.root_id,
            s.kind,
            s.sensor_type,
            s.kappa,
            s.execution_time,
            s.order,
            s.ready,
            s.position,
            0.0,
        )
        for s in sources
    )
    return TaskSourceView(positions, dets)
