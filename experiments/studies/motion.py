"""Motion control studies of thesis §6.1: obstacle avoidance (§6.1.1, Figs 47-50) and robot
separation (§6.1.2, Figs 51-52).

``obstacle-shapes``: one robot at (25, 50) m, a target at (75, 50) m behind a 12 × 12 m test
obstacle centred at (50, 50) m whose concave opening faces the robot (−x). The thesis gives no
dimensions; it reports that the robot reached the target around every shape without collision.
Summary keys: ``tasks.completed_tasks`` (tasks finished), ``robots[].collisions`` (chassis
contact events).

``separation``: two robots of different primary types cross head-on, each driving to the
source of its own type beyond the other's start (Fig 51: positions not given; ours 30 m apart,
2 m lateral offset). Summary keys: ``tasks.completed_tasks``, ``robots[].collisions``; the
closest approach comes from the recorded trajectory.
"""

from __future__ import annotations

from typing import Any

from experiments.registry import Axis, Experiment, Metric, Part, ReportKey, Scale
from experiments.studies.common import BEHAVIOR, min_robot_distance, robots_sum

SHAPES = ("rectangular", "partially_concave", "concave", "strongly_concave")
FIGURES = {
    "rectangular": "Fig 47",
    "partially_concave": "Fig 48",
    "concave": "Fig 49",
    "strongly_concave": "Fig 50",
}


def _obstacle(shape: str) -> tuple[str, ...]:
    return (
        f'world.obstacles.items=[{{shape="{shape}", position=[50.0, 50.0], size=[12.0, 12.0], height=1.5}}]',
    )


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
        "world.obstacles.density=0.0",
        "swarm.count=1",
        'swarm.start="fixed"',
        "swarm.positions=[[25.0, 50.0]]",
        "swarm.start_yaw=0.0",
        'tasks.deployment="fixed"',
        "tasks.min_separation=0.0",
        'tasks.specs=[{kind="uncorrelated", count=1, execution_time=1.0, positions=[[75.0, 50.0]]}]',
    ),
    parts=(Part("avoid", axes=(Axis("shape", SHAPES, levels={s: _obstacle(s) for s in SHAPES}),)),),
    metrics=(
        Metric("reached", tasks_reached(1), "", "1 if the robot reached the target"),
        Metric("contacts", robots_sum("collisions"), "", "chassis contact events"),
    ),
    report=tuple(
        k
        for s in SHAPES
        for k in (
            ReportKey(
                f"{s}.reached",
                "reached",
                where={"shape": s},
                thesis=1.0,
                note=f"{FIGURES[s]}: avoided and reached (fraction of runs)",
            ),
            ReportKey(
                f"{s}.contacts",
                "contacts",
                where={"shape": s},
                thesis=0.0,
                note=f"{FIGURES[s]}: no collision (mean per run)",
            ),
        )
    ),
    scales={
        "tiny": Scale(1, ("run.duration=1.0",)),
        "small": Scale(3, ("run.duration=300.0",)),
        "full": Scale(10, ("run.duration=600.0",)),
    },
    requires=("behavior", "tasks"),
)

SEPARATION = Experiment(
    name="separation",
    description="two robots cross head-on to their sources: closest approach, contacts, reached",
    section="§6.1.2",
    overrides=BEHAVIOR
    + (
        "world.obstacles.density=0.0",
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
    requires=("behavior", "tasks"),
)

EXPERIMENTS = (OBSTACLE_SHAPES, SEPARATION)
