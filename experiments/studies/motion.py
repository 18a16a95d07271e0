"""Motion control studies of thesis §6.1: obstacle avoidance (§6.1.1, Figs 47-50) and robot
separation (§6.1.2, Figs 51-52).

``obstacle-shapes``: in a 60 × 60 m walled region, one robot at (13, 30) m facing +x, a target at
(47, 30) m behind a 12 × 12 m test obstacle centred at (30, 30) m whose concave opening faces
the robot (−x). The thesis gives no dimensions; it reports that the robot reached the target around every shape
without collision. Behind the obstacle the target is out of the primary sensor's line of
sight, so the robot heads for it the way a robot heads for a task allocated to it by auction:
with the communication behavior (§3.2.3.6), whose field reaches CR − 2 = 48 m. The planner is
a stand-in that has already allocated the target (:class:`AllocatedTarget`, the same geometry
and stand-in as tests/test_behavior_physics.py); the task manager judges arrival (Λ = 1 s).
Report: ``reached`` (shape → true when every run reached the target), ``contacts`` (shape →
chassis contact events, mean per run), ``reached_fraction`` and ``reach_time_s`` (shape →
fraction of runs, mean time to the target). A run stops once the target is done. Summary keys:
``tasks.completed_tasks`` (tasks finished), ``tasks.mean_time_to_complete``,
``robots[].collisions`` (chassis contact events).

``separation``: two robots of different primary types cross head-on, each driving to the
source of its own type beyond the other's start (Fig 51: positions not given; ours 30 m apart,
2 m lateral offset). Their primary sensors reach 50 m so that each sees its source (40 m away)
from the start, as in Fig 51. Summary keys: ``tasks.completed_tasks``, ``robots[].collisions``; the
closest approach comes from the recorded trajectory.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from controllers.brain import Brain
from experiments.registry import Axis, Experiment, Metric, Part, ReportKey, Scale
from experiments.studies.common import (
    BEHAVIOR,
    min_robot_distance,
    no_task_left,
    robots_sum,
    summary_value,
)
from mjswarm.types import PlannerOutput

SHAPES = ("rectangular", "partially_concave", "concave", "strongly_concave")
FIGURES = {
    "rectangular": "Fig 47",
    "partially_concave": "Fig 48",
    "concave": "Fig 49",
    "strongly_concave": "Fig 50",
}


SIZE, CENTRE = 60.0, (30.0, 30.0)  # m: the test region and the obstacle's centre
START, TARGET = (13.0, 30.0), (47.0, 30.0)  # m, 17 m either side of the obstacle's centre


def _obstacle(shape: str) -> tuple[str, ...]:
    return (
        f'world.obstacles.items=[{{shape="{shape}", position=[{CENTRE[0]}, {CENTRE[1]}], '
        "size=[12.0, 12.0], height=1.5}]",
    )


class AllocatedTarget:
    """Planner stand-in: task ``task_id`` at ``position`` (3,) m has been allocated to this robot
    (§4.2.2.4). It goes there with the communication behavior and holds (executing) once within
    ``arrive`` m."""

    def __init__(self, task_id: int, position: np.ndarray, arrive: float) -> None:
        self.task_id, self.position, self.arrive = task_id, np.asarray(position, float), arrive

    def observe(self, perception: Any, coverage: float) -> None:
        """No fitness to keep (``coverage``: the robot's fitness coverage, 0-1)."""

    def step(self, perception: Any, inbox: Sequence, blocked: bool = False) -> Any:
        near = float(np.linalg.norm(perception.position[:2] - self.position[:2])) < self.arrive
        return PlannerOutput(
            goal=self.position.copy(),
            goal_kind="communication",
            hold=near,
            engaged_task=self.task_id,
            role="worker",
        )


def allocated_target_brain(robot_id: int, scenario: Any, drive: Any, rng: np.random.Generator):
    """Controller factory: the behavior brain with the scenario's first (fixed) task, id 1,
    allocated to it."""
    x, y = scenario.tasks.specs[0].positions[0]
    planner = AllocatedTarget(1, np.array([x, y, 0.3]), scenario.allocation.arrive_distance)
    return Brain(robot_id, scenario, drive, rng, planner=planner)


def tasks_reached(count: int):
    """Metric: 1 when at least ``count`` tasks were completed (``tasks.completed_tasks``), else 0."""

    def fn(summary: dict[str, Any], sim: Any = None) -> float:
        return 1.0 if summary["tasks"]["completed_tasks"] >= count else 0.0

    return fn


OBSTACLE_SHAPES = Experiment(
    name="obstacle-shapes",
    description="one robot reaches a target behind convex and concave obstacles: reached? contacts?",
    section="§6.1.1",
    overrides=BEHAVIOR
    + (
        f"world.size={SIZE}",
        "world.obstacles.density=0.0",
        "swarm.count=1",
        'swarm.start="fixed"',
        f"swarm.positions=[[{START[0]}, {START[1]}]]",
        "swarm.start_yaw=0.0",
        'tasks.deployment="fixed"',
        "tasks.min_separation=0.0",
        'tasks.specs=[{kind="uncorrelated", count=1, execution_time=1.0, '
        f"positions=[[{TARGET[0]}, {TARGET[1]}]]}}]",
    ),
    controller=allocated_target_brain,
    parts=(Part("avoid", axes=(Axis("shape", SHAPES, levels={s: _obstacle(s) for s in SHAPES}),)),),
    metrics=(
        Metric("reached", tasks_reached(1), "", "1 if the robot reached the target"),
        Metric("contacts", robots_sum("collisions"), "", "chassis contact events"),
        Metric(
            "reach_time_s",
            summary_value("tasks", "mean_time_to_complete"),
            "s",
            "time to the target",
        ),
    ),
    report=tuple(
        k
        for s in SHAPES
        for k in (
            ReportKey(
                f"reached.{s}",
                "reached",
                stat="all",
                where={"shape": s},
                thesis=True,
                note=f"{FIGURES[s]}: avoided and reached (every run)",
            ),
            ReportKey(
                f"contacts.{s}",
                "contacts",
                where={"shape": s},
                thesis=0.0,
                note=f"{FIGURES[s]}: no collision (mean per run)",
            ),
            ReportKey(
                f"reached_fraction.{s}",
                "reached",
                where={"shape": s},
                thesis=1.0,
                note=f"{FIGURES[s]}: fraction of runs that reached the target",
            ),
            ReportKey(
                f"reach_time_s.{s}",
                "reach_time_s",
                where={"shape": s},
                unit="s",
                note=f"{FIGURES[s]} gives no time",
            ),
        )
    ),
    scales={
        "tiny": Scale(1, ("run.duration=1.0",)),
        "small": Scale(3, ("run.duration=300.0",)),
        "full": Scale(10, ("run.duration=600.0",)),
    },
    stop_when=no_task_left,
)

SEPARATION = Experiment(
    name="separation",
    description="two robots cross head-on to their sources: closest approach, contacts, reached",
    section="§6.1.2",
    overrides=BEHAVIOR
    + (
        "world.obstacles.density=0.0",
        "sensors.psr=50.0",
        "swarm.count=2",
        'swarm.start="fixed"',
        "swarm.positions=[[35.0, 50.0], [65.0, 52.0]]",
        "swarm.primary_types=[0, 1]",
        'tasks.deployment="fixed"',
        "tasks.min_separation=0.0",
        'tasks.specs=[{kind="uncorrelated", count=1, sensor_type=0, execution_time=1.0, positions=[[75.0, 52.0]]},'
        ' {kind="uncorrelated", count=1, sensor_type=1, execution_time=1.0, positions=[[25.0, 50.0]]}]',
    ),
    parts=(Part("cross"),),
    metrics=(
        Metric("reached", tasks_reached(2), "", "1 if both robots reached their sources"),
        Metric("contacts", robots_sum("collisions"), "", "chassis contact events, both robots"),
        Metric("min_separation_m", min_robot_distance, "m", "closest approach of the two robots"),
    ),
    report=(
        ReportKey("reached", "reached", thesis=1.0, note="Fig 52: both reached their sources"),
        ReportKey("contacts", "contacts", thesis=0.0, note="Fig 52: robots pass at clear distance"),
        ReportKey("min_separation_m", "min_separation_m", unit="m", note="Fig 52 gives no number"),
    ),
    scales={
        "tiny": Scale(1, ("run.duration=1.0",)),
        "small": Scale(3, ("run.duration=120.0",)),
        "full": Scale(10, ("run.duration=300.0",)),
    },
    stop_when=no_task_left,
    stop_check_s=5.0,
)

EXPERIMENTS = (OBSTACLE_SHAPES, SEPARATION)
