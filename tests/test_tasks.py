"""Tasks in the world (§4.1): execution rules, deployment, timeout, metrics (§6.5.1)."""

import numpy as np
import pytest

from mjswarm.allocation_metrics import convergence_time, cumulative_counts, fairness, linearity
from mjswarm.scenario import ScenarioError, TasksConfig, TaskSpec, default_scenario
from mjswarm.seeding import SeedStreams
from mjswarm.task_sources import EDGE, TASK_CLEARANCE, free_at
from mjswarm.task_sources import free_point as world_free_point
from mjswarm.tasks import TaskManager
from mjswarm.types import TaskKind
from mjswarm.world.arena import build_world
from mjswarm.world.obstacles import occupied

DT = 0.1
LEAF = TaskSpec(kind="uncorrelated", execution_time=3.0)


def free_point(rng):
    return np.array([*rng.uniform(0.0, 100.0, 2), 0.0])


def manager(*specs, seed=0, **kw):
    kw.setdefault("deployment", "random")
    return TaskManager(
        TasksConfig(specs=specs, **kw), 100.0, np.random.default_rng(seed), free_point
    )


def run(tm, robots, engaged, seconds, t0=0.0, types=None):
    """Step ``seconds`` with robots at ``robots`` (n, 3) engaged as given; return the events."""
    types = np.zeros(len(robots), int) if types is None else types
    events = []
    for k in range(round(seconds / DT)):
        events += tm.step(t0 + (k + 1) * DT, DT, robots, types, engaged)
    return events


def at(sources, ids=None):
    return np.array([s.position for s in sources if ids is None or s.task_id in ids])


def test_sync_task_waits_for_all_kappa_robots_and_completes_together():
    tm = manager(TaskSpec(kind="sync", subtasks=(TaskSpec(count=2, execution_time=3.0),)))
    a, b = tm.sources()
    assert a.kind == b.kind == TaskKind.SYNC_CORRELATED and a.root_id == b.root_id
    events = run(tm, at([a, b]), [a.task_id, None], 10.0)  # only one robot engaged
    assert not [e for e in events if e.kind in ("progress", "complete")]
    assert tm.progress(a.task_id) == 0.0
    events = run(tm, at([a, b]), [a.task_id, b.task_id], 2.9, t0=10.0)
    assert not [e for e in events if e.kind == "complete"]
    events = run(tm, at([a, b]), [a.task_id, b.task_id], 0.2, t0=12.9)
    done = {e.task_id for e in events if e.kind == "complete"}
    assert {a.task_id, b.task_id, a.root_id} <= done
    assert tm.completed.tolist() == [1, 1] and tm.sources() == []


def test_sync_task_restarts_after_an_interruption():
    tm = manager(TaskSpec(kind="sync", subtasks=(TaskSpec(count=2, execution_time=3.0),)))
    a, b = tm.sources()
    both = at([a, b])
    run(tm, both, [a.task_id, b.task_id], 2.0)
    assert tm.progress(a.task_id) == pytest.approx(2.0)
    away = both.copy()
    away[1] += [10.0, 0.0, 0.0]  # robot 1 leaves the arrival radius
    events = run(tm, away, [a.task_id, b.task_id], 0.1, t0=2.0)
    assert [e.kind for e in events] == ["restart"] and tm.progress(a.task_id) == 0.0
    events = run(tm, both, [a.task_id, b.task_id], 2.8, t0=2.1)
    assert not [e for e in events if e.kind == "complete"]  # needs a full Λ again
    events = run(tm, both, [a.task_id, b.task_id], 0.2, t0=4.9)
    assert a.root_id in {e.task_id for e in events if e.kind == "complete"}


def test_presence_needs_radius_sensor_type_and_engagement():
    tm = manager(LEAF)
    (s,) = tm.sources()
    near = s.position + [2.0, 0.0, 0.0]  # within the 2.5 m arrival radius
    run(tm, np.array([near + [1.0, 0, 0]]), [s.task_id], 5.0)  # 3 m away
    run(tm, np.array([near]), [s.task_id], 5.0, types=np.array([1]))  # wrong type
    run(tm, np.array([near]), [None], 5.0)  # not engaged
    assert len(tm.sources()) == 1 and tm.completed.sum() == 0
    events = run(tm, np.array([near]), [s.task_id], 3.0)
    assert [e.kind for e in events] == ["progress", "complete"]


def test_sequential_subtasks_run_in_order():
    tm = manager(
        TaskSpec(
            kind="sequential", subtasks=(TaskSpec(execution_time=2.0), TaskSpec(execution_time=2.0))
        )
    )
    first, second = sorted(tm.sources(), key=lambda s: s.order)
    assert (first.order, second.order, first.ready, second.ready) == (1, 2, True, False)
    both = at([first, second])
    run(tm, both[1:], [second.task_id], 5.0)  # the second alone makes no progress
    assert tm.progress(second.task_id) == 0.0
    events = run(tm, both, [first.task_id, second.task_id], 6.0, t0=5.0)
    completes = [e.task_id for e in events if e.kind == "complete"]
    assert completes.index(first.task_id) < completes.index(second.task_id)
    t_first = next(e.time for e in events if e.kind == "complete" and e.task_id == first.task_id)
    t_second = next(e.time for e in events if e.kind == "complete" and e.task_id == second.task_id)
    assert t_second - t_first == pytest.approx(2.0, abs=DT + 1e-9)


def test_nested_composite_completes():
    # R = T1 -> (T2 <-> T3) -> (T4 U T5): a sequential task whose steps are composites
    spec = TaskSpec(
        kind="sequential",
        subtasks=(
            TaskSpec(execution_time=1.0),
            TaskSpec(kind="sync", subtasks=(TaskSpec(count=2, execution_time=2.0),)),
            TaskSpec(
                kind="correlated",
                subtasks=(
                    TaskSpec(execution_time=1.0),
                    TaskSpec(sensor_type=1, execution_time=3.0),
                ),
            ),
        ),
    )
    tm = manager(spec)
    leaves = tm.sources()
    assert len(leaves) == 5 and len({s.root_id for s in leaves}) == 1
    kinds = sorted(int(s.kind) for s in leaves)
    assert kinds == [2, 2, 3, 3, 4]
    ready = {s.task_id: s.ready for s in leaves}
    assert sum(ready.values()) == 1  # only T1 can start
    pos = at(leaves)
    ids = [s.task_id for s in leaves]
    types = np.array([s.sensor_type for s in leaves])
    events = run(tm, pos, ids, 8.0, types=types)
    root_done = [e for e in events if e.kind == "complete" and e.task_id == leaves[0].root_id]
    assert len(root_done) == 1
    assert root_done[0].time == pytest.approx(1.0 + 2.0 + 3.0, abs=3 * DT + 1e-9)
    assert tm.completed.tolist() == [1] * 5


def test_constant_density_replaces_a_completed_task():
    tm = manager(
        LEAF, TaskSpec(kind="uncorrelated", count=2), deployment="constant_density", seed=2
    )
    assert tm.active_count == 3
    first = tm.sources()[0]
    events = run(tm, np.array([first.position]), [first.task_id], 3.1)
    assert [e.kind for e in events].count("spawn") == 4  # 3 initial + 1 replacement
    assert tm.active_count == 3 and first.task_id not in {s.task_id for s in tm.sources()}
    assert tm.summary()["completed_tasks"] == 1


def test_random_deployment_keeps_ten_metres_between_tasks():
    tm = manager(TaskSpec(count=12), seed=5)
    xy = at(tm.sources())[:, :2]
    d = np.linalg.norm(xy[:, None] - xy[None], axis=2) + np.eye(len(xy)) * 1e9
    assert d.min() >= 10.0


def test_regional_and_fixed_deployments_place_tasks_where_told():
    tm = manager(TaskSpec(count=6), deployment="regional", region=(75.0, 0.0, 100.0, 100.0))
    assert np.all(at(tm.sources())[:, 0] >= 75.0)
    fixed = manager(TaskSpec(count=2, positions=((10.0, 20.0), (30.0, 40.0))), deployment="fixed")
    assert at(fixed.sources())[:, :2].tolist() == [[10.0, 20.0], [30.0, 40.0]]


def test_timeout_releases_the_task_and_its_robots():
    tm = manager(TaskSpec(kind="sync", subtasks=(TaskSpec(count=2),)), timeout=5.0)
    a, _b = tm.sources()
    events = run(tm, at([a]), [a.task_id], 6.0)
    timeouts = [e for e in events if e.kind == "timeout"]
    assert len(timeouts) == 1 and timeouts[0].robots == (0,)
    assert timeouts[0].time == pytest.approx(5.1, abs=DT)
    # the released robot is not counted again until it disengages
    assert not [e for e in run(tm, at([a]), [a.task_id], 10.0, t0=6.0) if e.kind == "timeout"]
    run(tm, at([a]), [None], 0.1, t0=16.0)
    assert [e.kind for e in run(tm, at([a]), [a.task_id], 5.1, t0=16.1)] == ["timeout"]


def test_first_kappa_arrivals_are_the_staff():
    tm = manager(LEAF)
    (s,) = tm.sources()
    run(tm, np.array([s.position, s.position]), [s.task_id, None], 1.0)
    run(tm, np.array([s.position, s.position]), [s.task_id, s.task_id], 2.1, t0=1.0)
    assert tm.completed.tolist() == [1, 0]


def test_config_rejects_bad_task_specs():
    with pytest.raises(ScenarioError, match="kappa"):
        default_scenario(["tasks.specs=[{kind='uncorrelated', kappa=2}]"])
    with pytest.raises(ScenarioError, match="leaf"):
        default_scenario(
            ["tasks.specs=[{kind='sync', subtasks=[{kind='correlated', subtasks=[{}]}]}]"]
        )
    with pytest.raises(ScenarioError, match="region"):
        default_scenario(["tasks.deployment='regional'"])


def test_default_scenario_has_table11_tasks():
    tasks = default_scenario().tasks
    tm = TaskManager(tasks, 100.0, np.random.default_rng(0), free_point)
    kinds = sorted(int(s.kind) for s in tm.sources())
    assert kinds == [1, 1] + [3] * 6  # 2 uncorrelated + 3 two-robot sync tasks
    assert tasks.deployment == "constant_density" and tasks.min_separation == 10.0


def test_fairness_matches_table13_and_table14():
    assert fairness([27, 21.5, 19.5, 18.5, 13.5]) == pytest.approx(0.0847, abs=0.001)
    assert fairness([22, 21, 20, 19, 18]) == pytest.approx(0.0293, abs=0.001)
    assert fairness([5, 5, 5, 5]) == 0.0


def test_convergence_time_and_linearity_of_cumulative_allocations():
    # robots 0..3 complete a task in turn every 10 s, robot 0 also once early at t = 1 s
    log = [(1.0, 0)] + [(10.0 * k, k % 4) for k in range(1, 199)]
    times = np.arange(0.0, 2001.0, 10.0)
    cum = cumulative_counts(log, 4, times)
    assert cum[-1].sum() == len(log)
    t_conv = convergence_time(times, cum, tolerance=0.05)
    assert t_conv is not None and 40.0 <= t_conv <= 200.0
    assert convergence_time(times, cum, tolerance=1e-6) is None
    assert linearity(times, cum.sum(axis=1)) > 0.99
    bursty = np.where(times < 1000.0, 0.0, times - 1000.0) ** 2
    assert linearity(times, bursty) < 0.95


def _dense_world_leaves(check_leaves: bool) -> tuple[np.ndarray, tuple, float]:
    """Leaf positions (k, 3) m of 40 two-robot sync tasks deployed in the §6.5.1.2 field."""
    scenario = default_scenario(["world.obstacles.density=0.105", "world.obstacles.seed=105"])
    world = build_world(scenario, SeedStreams(0))
    size = scenario.world.size
    spec = TaskSpec(kind="sync", count=40, subtasks=(TaskSpec(count=2, execution_time=30.0),))
    tm = TaskManager(
        TasksConfig(specs=(spec,), deployment="random", min_separation=0.0),
        size,
        np.random.default_rng(1),
        lambda rng: world_free_point(world, size, rng),
        free_at=(lambda xy: free_at(world, size, xy)) if check_leaves else None,
    )
    return np.array([s.position for s in tm.sources()]), world.obstacles, size


def test_every_subtask_of_a_task_lies_on_free_ground_inside_the_region():
    # a sync task's subtasks sit tasks.spread m around its point: each must be as far from
    # the obstacles and the edge as the point itself, or nobody can ever reach it
    leaves, prims, size = _dense_world_leaves(check_leaves=True)
    assert len(leaves) == 80
    assert not occupied(prims, leaves[:, :2], margin=TASK_CLEARANCE - 1e-6).any()
    assert (leaves[:, :2] >= EDGE).all() and (leaves[:, :2] <= size - EDGE).all()
    # checking only the task's point puts some subtasks into obstacles
    leaves, prims, _ = _dense_world_leaves(check_leaves=False)
    assert occupied(prims, leaves[:, :2], margin=0.0).any()
