"""The per-tick shortcuts of the move and account phases give the same run as the plain loop.

- ``TaskManager.sources()`` and ``Simulation.task_sources()`` are rebuilt only when the tasks'
  ``version`` changes; every way the sources can change (spawn, respawn, completion of a leaf,
  a sync group or a composite, a sequential predecessor making a subtask ready) must change it.
- ``TaskManager.step`` skips idle roots (nobody engaged, nobody present, nobody banned).
- ``MujocoBackend`` accounts energy after the substeps, checks chassis contacts only when a
  chassis touches something and reads warning counters once: energy, collisions, state and
  instability reports stay exactly those of the per-substep formulas.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from mjswarm.bench import bench_scenario
from mjswarm.dynamics import _WARNINGS, MujocoBackend, Unstable
from mjswarm.scenario import TasksConfig, TaskSpec
from mjswarm.seeding import SeedStreams
from mjswarm.task_sources import leaf_count
from mjswarm.tasks import TaskManager
from mjswarm.world.arena import build_world
from tests.helpers import one_robot

DT = 0.1


def leaf(**kw) -> TaskSpec:
    return TaskSpec(kind="uncorrelated", **kw)


SPEC_SETS = {
    "uncorrelated": (leaf(count=3, execution_time=1.0),),
    "sync": (TaskSpec(kind="sync", count=2, subtasks=(leaf(count=2, execution_time=1.0),)),),
    "sequential": (
        TaskSpec(
            kind="sequential",
            count=2,
            subtasks=(leaf(execution_time=0.5), leaf(sensor_type=1, kappa=2), leaf()),
        ),
    ),
    "nested": (
        TaskSpec(
            kind="correlated",
            subtasks=(
                leaf(count=2, kappa=2, execution_time=0.5),
                TaskSpec(kind="sync", subtasks=(leaf(count=2, execution_time=0.5),)),
                TaskSpec(kind="sequential", subtasks=(leaf(), leaf(sensor_type=1))),
            ),
        ),
        leaf(count=2, execution_time=0.5),
    ),
}


def free_point(rng: np.random.Generator) -> np.ndarray:
    return np.array([*rng.uniform(0.0, 60.0, 2), 0.0])


def manager(cls, specs, deployment: str, respawn: bool, timeout: float) -> TaskManager:
    cfg = TasksConfig(
        specs=specs,
        deployment=deployment,
        respawn=respawn,
        timeout=timeout,
        min_separation=4.0,
    )
    return cls(cfg, 60.0, np.random.default_rng(3), free_point)


def rebuilt(tm: TaskManager) -> list[tuple]:
    """The sources as ``sources()`` computes them without its cache, as comparable tuples."""
    out: list = []
    for root in tm._roots:
        tm._collect(root, True, out)
    return [as_tuple(s) for s in out]


def as_tuple(s) -> tuple:
    fields = (s.task_id, s.root_id, s.kind, s.sensor_type, s.kappa, s.execution_time, s.order)
    return (*fields, s.ready, s.position.tobytes())


def node_states(tm: TaskManager) -> list[tuple]:
    """Every node's mutable execution state."""
    out = []

    def walk(n):
        out.append(
            (n.id, n.done, n.progress, dict(n.present), n.staff, n.engaged_since, set(n.banned))
        )
        for c in n.children:
            walk(c)

    for root in tm._roots:
        walk(root)
    return out


class Driver:
    """Synthetic robots: each picks a source (mostly of its type and ready), stands near it
    (sometimes too far) and engages it (sometimes not, or on an unknown id)."""

    def __init__(self, n: int, seed: int) -> None:
        self.rng = np.random.default_rng(seed)
        self.types = np.arange(n) % 2
        self.pos = self.rng.uniform(0.0, 60.0, size=(n, 3))
        self.goal: list[int | None] = [None] * n

    def inputs(self, sources) -> tuple[np.ndarray, list[int | None]]:
        rng = self.rng
        by_id = {s.task_id: s for s in sources}
        for i in range(len(self.goal)):
            if self.goal[i] not in by_id or rng.random() < 0.02:
                fit = [
                    s
                    for s in sources
                    if rng.random() < 0.2 or (s.sensor_type == self.types[i] and s.ready)
                ]
                pick = fit[rng.integers(len(fit))].task_id if fit and rng.random() < 0.8 else None
                self.goal[i] = pick
            if self.goal[i] is not None:
                spread = 0.7 if rng.random() < 0.97 else 5.0
                self.pos[i] = by_id[self.goal[i]].position + rng.normal(0.0, spread, 3)
        engaged = [g if rng.random() < 0.95 else rng.choice([None, 9999]) for g in self.goal]
        return self.pos.copy(), engaged


class SteppingEveryRoot(TaskManager):
    """The reference: ``step`` without the idle-root shortcut."""

    @staticmethod
    def _idle(root, busy) -> bool:
        return False


CASES = [
    (name, deployment, respawn, timeout)
    for name in SPEC_SETS
    for deployment, respawn in (("random", False), ("random", True), ("constant_density", False))
    for timeout in (math.inf, 3.0)
]


@pytest.mark.parametrize(("name", "deployment", "respawn", "timeout"), CASES)
def test_sources_cache_and_idle_roots_match_the_uncached_loop(name, deployment, respawn, timeout):
    specs = SPEC_SETS[name]
    tm = manager(TaskManager, specs, deployment, respawn, timeout)
    ref = manager(SteppingEveryRoot, specs, deployment, respawn, timeout)
    driver = Driver(10, seed=len(name))
    seen = {"spawn": 0, "complete": 0, "restart": 0, "version changes": 0}
    before, version = rebuilt(tm), tm.version
    for k in range(600):
        sources = tm.sources()
        assert [as_tuple(s) for s in sources] == rebuilt(tm)
        assert all(not s.position.flags.writeable for s in sources)
        positions, engaged = driver.inputs(sources)
        t = (k + 1) * DT
        events = tm.step(t, DT, positions, driver.types, engaged)
        want = ref.step(t, DT, positions.copy(), driver.types, engaged)
        assert events == want
        assert node_states(tm) == node_states(ref)
        assert tm.completed.tolist() == ref.completed.tolist()
        now = rebuilt(tm)
        if now != before:  # whatever changed the sources must have changed the version
            assert tm.version != version, (k, events)
            seen["version changes"] += 1
        before, version = now, tm.version
        for e in events:
            if e.kind in seen:
                seen[e.kind] += 1
    assert tm.summary() == ref.summary()
    assert seen["complete"] > 0 and seen["version changes"] > 0, seen
    if deployment == "constant_density" or respawn:
        assert seen["spawn"] > len(specs), seen


def test_sequential_readiness_changes_the_version():
    tm = manager(TaskManager, SPEC_SETS["sequential"][:1], "random", False, math.inf)
    first = next(s for s in tm.sources() if s.order == 1)
    second = next(s for s in tm.sources() if s.root_id == first.root_id and s.order == 2)
    assert not second.ready
    version = tm.version
    robot = np.array([first.position])
    events = []
    for k in range(10):
        events += tm.step((k + 1) * DT, DT, robot, np.zeros(1, int), [first.task_id])
    assert any(e.kind == "complete" and e.task_id == first.task_id for e in events)
    assert tm.version != version
    again = next(s for s in tm.sources() if s.task_id == second.task_id)
    assert again.ready


def test_task_sources_view_is_reused_until_the_tasks_change():
    sim = one_robot(
        [
            "tasks.deployment='fixed'",
            "tasks.min_separation=0.0",
            "tasks.specs=[{kind='uncorrelated', count=2, execution_time=1.0, "
            "positions=[[50.0, 50.0], [80.0, 80.0]]}]",
        ]
    )
    view = sim.task_sources()
    assert sim.task_sources() is view and not view.positions.flags.writeable
    target = next(d.task_id for d in view.detections if d.position[0] == 50.0)
    views = []
    for _ in range(30):
        got = sim.task_sources()
        fresh = sim._build_task_sources()
        assert got.positions.tobytes() == fresh.positions.tobytes()
        assert [as_tuple(d) for d in got.detections] == [as_tuple(d) for d in fresh.detections]
        if not any(v is got for v in views):
            views.append(got)
        sim.time += DT
        sim.tasks.step(sim.time, DT, np.array([[50.0, 50.0, 0.0]]), np.zeros(1, int), [target])
    assert sim.tasks.summary()["completed_tasks"] == 1
    assert [d.task_id for d in sim.task_sources().detections] != [target]
    assert len(sim.task_sources().detections) == 1
    assert len(views) == 2  # one view before the completion, one after


# -- the MuJoCo backend -------------------------------------------------------------------------


def backends(n: int) -> tuple[MujocoBackend, MujocoBackend]:
    sc = bench_scenario(n, 10, "mujoco", "behavior")
    world = build_world(sc, SeedStreams(2), leaf_count(sc.tasks.specs))
    return MujocoBackend(world, world.compile()), MujocoBackend(world, world.compile())


def reference_advance(b: MujocoBackend, substeps: int) -> None:
    """The per-substep accounting: energy Σ|τ·ω|·dt and chassis contacts after every step."""
    m, d = b.model, b.data
    dt = m.opt.timestep
    b._tick_contact[:] = False
    for _ in range(substeps):
        mujoco.mj_step(m, d)
        power = np.abs(d.actuator_force[b.act] * d.qvel[b.wheel_dof])
        b.energy += power.sum(axis=1) * dt
        now = np.zeros(b.n, dtype=bool)
        if d.ncon:
            hit = b._geom_robot[d.contact.geom[: d.ncon]]
            now[hit[hit >= 0]] = True
        b.collisions += now & (d.time - b._last_contact > b.COLLISION_GAP)
        b._last_contact[now] = d.time
        b._tick_contact |= now


def reference_state(b: MujocoBackend) -> tuple[np.ndarray, ...]:
    d = b.data
    heading = d.xmat[b.body].reshape(-1, 3, 3)[:, :, 0]
    yaw = np.arctan2(heading[:, 1], heading[:, 0])
    vel = d.qvel[b.qvel_adr[:, None] + np.arange(3)]
    return d.xpos[b.body], yaw, heading, vel, d.qvel[b.wheel_dof], b._tick_contact


def test_backend_energy_collisions_and_state_match_the_per_substep_formulas():
    fast, ref = backends(20)
    rng = np.random.default_rng(0)
    for tick in range(120):
        if tick % 15 == 0:
            wheels = rng.uniform(-25.0, 25.0, size=(20, 2))
        fast.set_wheels(wheels)
        ref.set_wheels(wheels)
        fast.advance(5)
        reference_advance(ref, 5)
        assert fast.energy.tobytes() == ref.energy.tobytes()
        assert fast.collisions.tolist() == ref.collisions.tolist()
        assert fast._last_contact.tobytes() == ref._last_contact.tobytes()
        s = fast.state()
        got = (s.position, s.yaw, s.heading, s.velocity, s.wheel_speeds, s.chassis_contact)
        for a, b in zip(got, reference_state(ref), strict=True):
            assert a.dtype == b.dtype and a.shape == b.shape and a.tobytes() == b.tobytes()
    assert fast.collisions.sum() > 0  # the contact path was exercised


def test_warning_checks_report_what_the_per_warning_loop_reports():
    fast, _ = backends(2)
    seen = dict.fromkeys(_WARNINGS, 0)

    def reference() -> str:
        for w in _WARNINGS:
            count = fast.data.warning[w].number
            if count > seen[w]:
                seen[w] = count
                return f"MuJoCo warning {mujoco.mjtWarning(w).name} at t={fast.data.time:.3f} s"
        return "ok"

    rng = np.random.default_rng(1)
    reports = 0
    for k in range(300):
        w = _WARNINGS[int(rng.integers(len(_WARNINGS)))]
        if k % 4 == 0:
            fast.data.warning[w].number += int(rng.integers(0, 3))
        if k % 23 == 0:
            fast.data.warning[w].number = 0  # mj_resetData clears the counters
        want = reference()
        try:
            fast._check_stable()
            got = "ok"
        except Unstable as err:
            got = err.reason
        assert got == want
        reports += got != "ok"
    assert reports > 5


def test_non_finite_state_is_reported():
    fast, _ = backends(2)
    fast.advance(1)
    fast.data.qpos[0] = np.nan
    with pytest.raises(Unstable, match="non-finite state"):
        fast._check_stable()


def test_a_run_with_task_completions_is_unchanged_by_the_view_cache():
    overrides = [
        "swarm.count=2",
        "tasks.deployment='fixed'",
        "tasks.respawn=true",
        "tasks.min_separation=0.0",
        "tasks.specs=[{kind='uncorrelated', count=2, execution_time=1.0, "
        "positions=[[53.0, 50.0], [47.0, 52.0]]}]",
    ]

    def run(cache: bool) -> tuple[dict, np.ndarray]:
        sim = one_robot(overrides)
        if not cache:
            sim.task_sources = sim._build_task_sources
        result = sim.run(20.0)
        skip = ("wall_time_s", "real_time_factor")
        return {k: v for k, v in result.summary.items() if k not in skip}, sim.trajectory_array()[1]

    (summary, poses), (want, want_poses) = run(True), run(False)
    assert summary["tasks"]["completed_tasks"] >= 2
    assert summary == want and poses.tobytes() == want_poses.tobytes()


def test_a_run_freezes_its_objects_for_the_garbage_collector_and_unfreezes_them_after():
    import gc

    sim = one_robot(["run.duration=0.5"])
    frozen_during = []
    sim.recorders.append(
        type(
            "Probe",
            (),
            {
                "on_start": lambda self, s: None,
                "on_tick": lambda self, s, t: frozen_during.append(gc.get_freeze_count()),
                "on_end": lambda self, s, r: None,
            },
        )()
    )
    assert gc.get_freeze_count() == 0
    sim.run()
    assert min(frozen_during) > 0 and gc.get_freeze_count() == 0
    gc.freeze()  # a caller that froze its own objects keeps them frozen
    try:
        before = gc.get_freeze_count()
        one_robot(["run.duration=0.2"]).run()
        assert gc.get_freeze_count() > before // 2  # not unfrozen (a few may have been freed)
    finally:
        gc.unfreeze()
