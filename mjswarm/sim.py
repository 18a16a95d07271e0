"""The simulation loop: the phases of thesis §5.3 / Fig 45 as separate steps of one tick.

detect (sensors → Perceptions) · deliver (communication medium → inboxes) · decide
(controllers → wheel commands, outboxes) · update/status/allocate happen inside the
controllers (maps, fitness, auction) · actuate (wheel commands, faults) · move (dynamics
backend, several physics steps per control tick) · account (tasks, metrics) · render
(recorders, only when asked for).

What a tick hands its recorders and a run returns is ``mjswarm.run_records``; the summary a
run ends with, ``mjswarm.run_summary``; where task sources are put and how the sensors see
them, ``mjswarm.task_sources``.
"""

from __future__ import annotations

import gc
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from mjswarm.chunks import ChunkedArray
from mjswarm.comms import Medium
from mjswarm.config_schema import to_dict
from mjswarm.controller_registry import (
    RobotControllerFactory,
    SwarmController,
    SwarmSetup,
    lookup,
)
from mjswarm.dynamics import MujocoBackend, RobotState, Unstable
from mjswarm.faults import AllocationWatch, FaultInjector
from mjswarm.kinematic import KinematicBackend
from mjswarm.outputs import write_json_atomic, write_npz
from mjswarm.perceptions import Perceptions
from mjswarm.robot import drive_params
from mjswarm.robot_limits import robot_slope_limits, with_robot_limits
from mjswarm.run_records import Recorder, RunResult, TickRecord
from mjswarm.run_summary import run_summary, terrain_summary, unreachable_tasks
from mjswarm.scenario import Scenario, ScenarioError
from mjswarm.seeding import SeedStreams
from mjswarm.sensors import SENSOR_HEIGHT, Sensors, TaskSourceView
from mjswarm.task_sources import TASK_HEIGHT, free_at, free_point, leaf_count, task_source_view
from mjswarm.tasks import TaskManager
from mjswarm.tipping import TipWatch
from mjswarm.types import Perception, SwarmOutputs
from mjswarm.world.arena import MARKER_HIDDEN_Z, World, build_world
from mjswarm.world.terrain import Terrain


class Simulation:
    """One run of a scenario: world, backend, sensors, controllers, accounting.

    The robots run the registered controller ``scenario.controller.name`` names
    (``mjswarm.controller_registry``), or, given a ``controller_factory``, the caller's own
    per-robot controllers inside it."""

    def __init__(
        self,
        scenario: Scenario,
        controller_factory: RobotControllerFactory | None = None,
        recorders: Sequence[Recorder] = (),
        trajectory_stride: int = 1,
        terrain: Terrain | None = None,
    ) -> None:
        scenario = with_robot_limits(scenario)  # e.g. the slope limit the robot really has
        self.scenario = scenario
        make_controller = lookup(scenario)  # an unknown controller.name fails before the build
        self.streams = SeedStreams(scenario.run.seed)
        t0 = time.perf_counter()
        self.world: World = build_world(
            scenario, self.streams, leaf_count(scenario.tasks.specs), terrain=terrain
        )
        t1 = time.perf_counter()
        if scenario.run.dynamics == "kinematic":  # the thesis's own model (§5.1)
            self.backend = KinematicBackend(self.world)
        else:
            self.backend = MujocoBackend(self.world)
        # s: building the MJCF world, compiling it (with the backend's set-up)
        self.setup_time = {"world": t1 - t0, "compile": time.perf_counter() - t1}
        self.model, self.data = self.backend.model, self.backend.data
        n = len(self.world.robots)
        self.n = n
        self.sensors = Sensors(
            self.world,
            self.model,
            self.data,
            scenario.sensors,
            self.streams.per_robot("sensors", n),
        )
        self.comm_ok = np.ones(n, dtype=bool)  # communication units working (faults clear it)
        self.faulty = np.zeros(n, dtype=bool)  # any injected fault active (for recorders only)
        self.drive = drive_params(scenario.swarm.max_speed, scenario.swarm.max_turn_rate)
        setup = SwarmSetup(
            scenario,
            tuple(r.primary_type for r in self.world.robots),
            self.drive,
            self.streams,
            controller_factory,
        )
        self.team: SwarmController = make_controller(setup)  # all robots, stepped together
        self.controllers = self.team.controllers  # per robot (recorders look into them)
        self.recorders = list(recorders)
        self.dt = 1.0 / scenario.run.control_hz
        self.substeps = scenario.run.substeps
        self.tick = 0
        self.time = 0.0
        self.inboxes: list[list] = [[] for _ in range(n)]
        self.tasks = self._make_tasks()
        self._sources_key: tuple[TaskManager, int] | None = None  # task_sources() cache key
        self._sources_view: TaskSourceView | None = None
        self.task_events: list = []  # TaskEvents of the last tick
        self.medium = Medium(
            scenario.comms,
            self.streams.generator("comms"),
            self._comm_blocked if scenario.comms.blocking else None,
        )
        self.comm_links: list[tuple[int, int]] = []  # (sender, receiver) of this tick's deliveries
        self._marker_mocap = np.array(
            [self.model.body(f"marker{k}").mocapid[0] for k in range(self.world.marker_count)],
            dtype=int,
        )
        self._update_markers()
        self.faults = FaultInjector(scenario.faults, self)
        self.watch = AllocationWatch(n, self.team.observer)
        self.distance = np.zeros(n)
        self.trajectory_stride = max(1, trajectory_stride)
        self.trajectory_t = ChunkedArray((), float)  # s, per recorded tick
        self.trajectory = ChunkedArray((n, 4), float)  # x, y, z m, yaw rad per recorded tick
        self.orientation = ChunkedArray((n, 4), float)  # chassis quaternion w, x, y, z
        self.tipping = TipWatch(n, np.radians(robot_slope_limits().tip))
        self.newly_tipped = np.zeros(0, dtype=int)  # robots that tipped over this tick
        self.phase_time = dict.fromkeys(("detect", "decide", "deliver", "move", "account"), 0.0)
        self._last_pos = self.backend.state().position
        self._record_pose(self.backend.state())

    # -- construction -----------------------------------------------------------------------
    def _free_point(self, rng: np.random.Generator) -> np.ndarray:
        """A uniform random obstacle-free point on the terrain (x, y, z) m, z at marker height."""
        return free_point(self.world, self.scenario.world.size, rng)

    def _make_tasks(self) -> TaskManager:
        terrain = self.world.terrain
        cfg = self.scenario.tasks
        try:
            return TaskManager(
                cfg,
                self.world.region,
                self.streams.generator("tasks"),
                self._free_point,
                height_at=lambda x, y: float(terrain.height(x, y)) + TASK_HEIGHT,
                free_at=lambda xy: free_at(self.world, self.scenario.world.size, xy),
            )
        except RuntimeError as err:  # no free point to deploy a task at
            key = "tasks.region" if cfg.deployment == "regional" else "tasks.specs"
            raise ScenarioError(self.scenario.source, key, str(err)) from None

    def _comm_blocked(self, p0: np.ndarray, p1: np.ndarray) -> np.ndarray:
        """Communication blocking by obstacles and terrain (comms.blocking)."""
        lift = np.array([0.0, 0.0, SENSOR_HEIGHT])
        return ~self.sensors.rays.segment_clear(np.atleast_2d(p0) + lift, np.atleast_2d(p1) + lift)

    def _update_markers(self) -> None:
        """Move the task-source marker bodies to the sources (parked out of sight otherwise)."""
        k = len(self._marker_mocap)
        if k == 0:
            return
        pos = np.zeros((k, 3))
        pos[:, 2] = MARKER_HIDDEN_Z
        sources = self.tasks.sources()[:k]
        for j, src in enumerate(sources):
            pos[j] = src.position
        self.data.mocap_pos[self._marker_mocap] = pos

    # -- the phases of one tick -------------------------------------------------------------
    def task_sources(self) -> TaskSourceView:
        """Task sources the primary sensors can detect now (rebuilt only when the tasks'
        ``version`` changed: sources appear, complete or become ready only then)."""
        key = (self.tasks, self.tasks.version)
        if self._sources_key != key:
            self._sources_view = self._build_task_sources()
            self._sources_key = key
        return self._sources_view

    def _build_task_sources(self) -> TaskSourceView:
        """The TaskSourceView of ``tasks.sources()``: positions (k, 3) m and detection
        templates (distance 0)."""
        return task_source_view(self.tasks.sources())

    def detect(self, state: RobotState) -> Perceptions:
        return self.sensors.sense(self.time, state, self.task_sources())

    def decide(self, perceptions: Sequence[Perception]) -> SwarmOutputs:
        """Every robot's output of the tick, as columns (a controller's list made one)."""
        return SwarmOutputs.of(self.team.step(perceptions, self.inboxes))

    def deliver(self, outputs: SwarmOutputs, state: RobotState) -> None:
        """Communication medium (§5.4): outboxes of this decision → inboxes for the next one."""
        has_unit = self.sensors.comm_units & self.comm_ok
        self.inboxes = self.medium.deliver(self.time, outputs.outboxes, state.position, has_unit)
        self.comm_links = [(m.sender, i) for i, inbox in enumerate(self.inboxes) for m in inbox]

    def actuate(self, outputs: SwarmOutputs) -> None:
        self.faults.apply(self.time)
        self.backend.set_wheels(outputs.wheels)  # (n, 2) rad/s

    def move(self) -> RobotState:
        self.backend.advance(self.substeps)
        self.tick += 1
        self.time = self.tick * self.dt
        return self.backend.state()

    def account(self, state: RobotState, outputs: SwarmOutputs) -> None:
        self.watch.update(self.time)
        self.task_events = self.tasks.step(
            self.time, self.dt, state.position, self.sensors.primary_types, outputs.engaged
        )
        if self.task_events:
            self._update_markers()
        step = state.position[:, :2] - self._last_pos[:, :2]
        self.distance += np.sqrt((step * step).sum(axis=1))  # np.linalg.norm(step, axis=1)
        self._last_pos = state.position
        self.newly_tipped = self.tipping.update(self.time, state.up_z)
        if self.tipping.tipped.any() or self.sensors.health.tipped.any():
            self.sensors.health.tipped[:] = self.tipping.tipped  # the tilt sensor
        if self.tick % self.trajectory_stride == 0:
            self._record_pose(state)

    def _record_pose(self, state: RobotState) -> None:
        self.trajectory_t.append(self.time)
        self.trajectory.append(np.column_stack([state.position, state.yaw]))
        self.orientation.append(np.array(state.quat, dtype=float))

    def spill_to(self, folder: Path) -> None:
        """Keep the recorded trajectory in an anonymous file in ``folder`` rather than in memory
        (memory flat in run length; ``trajectory_array`` still reads it all)."""
        for record in (self.trajectory_t, self.trajectory, self.orientation):
            record.spill_to(folder)

    def step(self) -> TickRecord:
        """Advance one control tick; raises Unstable."""
        clock = time.perf_counter
        pt = self.phase_time
        t0 = clock()
        state = self.backend.state()
        perceptions = self.detect(state)
        t1 = clock()
        outputs = self.decide(perceptions)
        t2 = clock()
        self.deliver(outputs, state)
        self.actuate(outputs)
        t3 = clock()
        new_state = self.move()
        t4 = clock()
        self.account(new_state, outputs)
        t5 = clock()
        pt["detect"] += t1 - t0
        pt["decide"] += t2 - t1
        pt["deliver"] += t3 - t2
        pt["move"] += t4 - t3
        pt["account"] += t5 - t4
        record = TickRecord(self.tick, self.time, new_state, perceptions, outputs)
        for r in self.recorders:
            r.on_tick(self, record)
        return record

    # -- whole run --------------------------------------------------------------------------
    def run(
        self, duration: float | None = None, progress: Callable[[float, float], None] | None = None
    ) -> RunResult:
        """Run for ``duration`` s (default: the scenario's); ``progress(sim_t, wall_s)`` is called
        every tick. Instability stops the run with status "unstable" and the time it happened."""
        duration = self.scenario.run.duration if duration is None else duration
        ticks = int(round(duration / self.dt))
        for r in self.recorders:
            r.on_start(self)
        # The objects built so far (world, brains, maps: ~200 k at 1,000 robots) live all run;
        # frozen, the cyclic garbage collector stops rescanning them (unless the caller froze).
        freeze = gc.isenabled() and gc.get_freeze_count() == 0
        if freeze:
            gc.freeze()
        t0 = time.perf_counter()
        status, reason = "ok", None
        try:
            for _ in range(ticks):
                self.step()
                if progress is not None:
                    progress(self.time, time.perf_counter() - t0)
                if self.newly_tipped.size and self.scenario.run.stop_on_tip:
                    status = "tipped"
                    ids = ", ".join(map(str, self.newly_tipped.tolist()))
                    reason = f"robot {ids} tipped over at t={self.time:.1f} s (run.stop_on_tip)"
                    break
        except Unstable as err:
            status, reason = "unstable", err.reason
        except KeyboardInterrupt:
            status, reason = "interrupted", f"interrupted at t={self.time:.1f} s"
        finally:
            if freeze:
                gc.unfreeze()
        wall = time.perf_counter() - t0
        result = RunResult(status, reason, self.time, wall)
        result.summary = self.summary(result)
        for r in self.recorders:
            r.on_end(self, result)
        return result

    def summary(self, result: RunResult) -> dict[str, Any]:
        """The summary.json content for this run (``mjswarm.run_summary``)."""
        return run_summary(self, result)

    def unreachable_tasks(self, state: RobotState) -> list[dict[str, Any]]:
        """The open task sources no upright robot can reach now (``mjswarm.run_summary``)."""
        return unreachable_tasks(self, state)

    def terrain_summary(self) -> dict[str, Any]:
        """The terrain's kind, hfield shape and, for a mesh, how far the hfield is from it
        (RMS and max height error at the cell centres, m)."""
        return terrain_summary(self)

    def save_outputs(self, out: Path, result: RunResult) -> None:
        """Write ``trajectory.npz`` (``time``, ``poses`` x, y, z, yaw and ``quat`` w, x, y, z, the
        full chassis orientation), the resolved ``scenario.json`` and, last, ``summary.json`` to
        ``out``, each atomically (mjswarm.outputs)."""
        out.mkdir(parents=True, exist_ok=True)
        write_npz(
            out / "trajectory.npz",
            {"time": self.trajectory_t, "poses": self.trajectory, "quat": self.orientation},
        )
        write_json_atomic(out / "scenario.json", to_dict(self.scenario))  # exactly what ran
        write_json_atomic(out / "summary.json", result.summary)

    def trajectory_array(self) -> tuple[np.ndarray, np.ndarray]:
        """Recorded times (T,) s and poses (T, n, 4): x, y, z m and yaw rad."""
        return self.trajectory_t.array(), self.trajectory.array()
