"""Two healthy robots gather at a synchronously correlated task (§4.1.3) through the auction
(§4.2.2) and complete it without any recorded failure — also beside a boundary wall, where the
wall's repulsion and the manager's separation force push the worker back from its subtask."""

from __future__ import annotations

import pytest

from mjswarm.scenario import default_scenario
from mjswarm.sim import Simulation


def gathering(x: float, dynamics: str, density: float = 0.0) -> Simulation:
    """A 2-robot sync task at (x, 50) m (subtasks 2.5 m either side in x); the manager-to-be
    starts 6 m from it facing it, the other robot 25 m farther."""
    return Simulation(
        default_scenario(
            [
                "swarm.count=2",
                'swarm.start="fixed"',
                f"swarm.positions=[[{x + 6.0}, 50.0], [{x + 31.0}, 52.0]]",
                "swarm.start_yaw=3.14159",
                f'run.dynamics="{dynamics}"',
                'tasks.deployment="fixed"',
                'tasks.specs=[{kind="sync", count=1, positions=[['
                + f"{x}, 50.0]]"
                + ', subtasks=[{kind="uncorrelated", count=2, execution_time=30.0}]}]',
                f"world.obstacles.density={density}",
                "allocation.fitness='table6'",
            ]
        )
    )


@pytest.mark.parametrize(
    ("x", "dynamics"),
    [(50.0, "kinematic"), (4.0, "kinematic"), (4.0, "mujoco")],
    ids=["open-kinematic", "wall-kinematic", "wall-mujoco"],
)
def test_two_healthy_robots_complete_a_sync_task_with_no_failure(x, dynamics):
    sim = gathering(x, dynamics)
    for _ in range(int(150.0 / sim.dt)):
        sim.step()
        if sim.tasks.summary()["completed_tasks"] >= 1:
            break
    summary = sim.tasks.summary()
    assert summary["completed_tasks"] == 1, "the sync task was not completed within 150 s"
    assert summary["per_robot_completed"] == [1, 1]
    for planner in sim.team.planners:
        assert planner.fitness.communication_failures == 0
        assert planner.fitness.avoidance_failures == 0
