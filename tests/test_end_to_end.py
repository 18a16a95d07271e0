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
