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
TASK_CLEARANCE = 1.5  # m: a task source is at least this far from every obstacle
EDGE = 1.0  # m: and at least this far inside the region's edge


def leaf_count(specs: Sequence[TaskSpec]) -> int:
    """How many leaf (sub)tasks the task specs deploy at once (markers needed to show them)."""
    return sum(s.count * (1 if not s.subtasks else leaf_count(s.subtasks)) for s in specs)


def free_at(world: World, size: float, xy: np.ndarray) -> np.ndarray:
    """Whether each (x, y) point (k, 2) m may hold a task source: ``EDGE`` m inside the
    ``size`` m square region and ``TASK_CLEARANCE`` m from every obstacle; (k,) bool."""
    pts = np.asarray(xy, dtype=float).reshape(-1, 2)
    ok = ((pts >= EDGE) & (pts <= size - EDGE)).all(axis=1)
    prims = list(world.obstacles)
    if prims and ok.any():
        ok[ok] = ~obstacle_lib.occupied(prims, pts[ok], margin=TASK_CLEARANCE)
    return ok


def free_point(world: World, size: float, rng: np.random.Generator) -> np.ndarray:
    """A uniform random point of the ``size`` m square region that may hold a task source
    (``free_at``), (x, y, z) m, z at marker height; RuntimeError when 10,000 tries find none."""
    for _ in range(10_000):
        xy = rng.uniform(EDGE, size - EDGE, size=2)
        if free_at(world, size, xy)[0]:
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
