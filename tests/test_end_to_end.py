"""The embedded default scenario (thesis Table 11) end to end: tasks get done by auction."""

from __future__ import annotations

from mjswarm.scenario import default_scenario
from mjswarm.sim import Simulation


def test_default_scenario_completes_sync_tasks_by_auction():
    sim = Simulation(default_scenario(["run.duration=300"]))
    result = sim.run()
    s = result.summary
    assert s["status"] == "ok"
    roots = {root for (_t, _robot, _leaf, root) in sim.tasks.completion_log}
    # a two-robot synchronously correlated task can only finish with a partner found by auction
    sync_done = [r for r in roots if sum(1 for e in sim.tasks.completion_log if e[3] == r) == 2]
    assert sync_done, "no two-robot task completed"
    assert sum(r["tasks_allocated"] for r in s["robots"]) >= len(sync_done)
    assert all(r["messages_sent"] > 0 for r in s["robots"])
    assert s["tasks"]["completed_tasks"] >= 3
    assert sum(r["tasks_completed"] for r in s["robots"]) == s["tasks"]["completed_subtasks"]
    assert sum(r["collisions"] for r in s["robots"]) == 0  # open region: nobody bumps into anybody


def _correlated_two_type_run(comm_range: float):
    """Robot 0 (type 0) finds a two-type correlated task at (24, 50); the type-1 subtask can only
    be done by robot 1, 40 m away."""
    sim = Simulation(
        default_scenario(
            [
                "run.duration=120",
                "swarm.count=2",
                "swarm.start='fixed'",
                "swarm.positions=[[20.0, 50.0], [60.0, 50.0]]",
                "swarm.primary_types=[0, 1]",
                f"comms.range={comm_range}",
                "tasks.deployment='fixed'",
                'tasks.specs=[{kind="correlated", count=1, positions=[[24.0, 50.0]], subtasks=['
                '{kind="uncorrelated", sensor_type=0, execution_time=10.0}, '
                '{kind="uncorrelated", sensor_type=1, execution_time=10.0}]}]',
            ]
        )
    )
    return sim.run().summary


def test_robot_finding_a_correlated_task_recruits_a_robot_of_the_other_type_by_auction():
    s = _correlated_two_type_run(50.0)  # robot 1 hears the request and comes
    assert s["tasks"]["completed_tasks"] == 1
    assert s["robots"][1]["tasks_completed"] == 1 and s["robots"][1]["tasks_allocated"] == 1
    assert s["robots"][0]["messages_sent"] > 0


def test_unanswered_correlated_task_finder_still_does_its_own_subtask():
    s = _correlated_two_type_run(0.0)  # nobody hears it: clear the requests, work alone (§4.1.2)
    assert s["robots"][0]["tasks_completed"] == 1
    assert s["robots"][1]["tasks_allocated"] == 0
