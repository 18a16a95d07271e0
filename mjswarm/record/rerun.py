"""Rerun recording of a run (``mjswarm run ... --rerun FILE.rrd [--rerun-spawn |
--rerun-connect [ADDR]] [--rerun-every N]``).

Entity layout (metres, world frame, z up; timelines ``sim_time`` (duration, s) and ``tick``):

- static scenery (:mod:`mjswarm.record.rerun_scenery`): ``world/terrain``,
  ``world/obstacles/*``, ``world/region``, ``world/banned``, ``world/robots/<id>/primary_range``;
- every ``every``-th control tick (buffered, sent every ``flush_every`` s of sim time):
  ``world/robots/<id>`` pose (Transform3D), ``.../chassis`` box coloured by state (free,
  manager, worker, faulty), ``.../forces/final`` and ``.../forces/<behavior>``: the robot's
  coordinated force and each behavior's potential-field force (thesis §3.2), arrows in the
  robot's own frame so they ride with it (an inactive behavior logs an empty batch);
  ``world/obstacle_hits`` (obstacle-sensor hit points); ``world/tasks`` markers coloured by
  state; ``world/comm_links``; time series ``robots/<id>/speed`` (m/s), ``energy`` (J),
  ``up_z`` (z of the chassis up axis: 1 upright, < 0 upside down), ``tasks_completed``, ``fitness/<term>``, ``activity/<name>``;
- every ``trail_every`` s ``world/trails/<id>``; every ``coverage_every`` s ``maps/coverage``
  (the team's coverage-map visits), ``swarm/coverage``, and each robot's own time-varying maps
  (§3.2.3.5) ``robots/<id>/maps/<map>`` (coverage, obstacle, target, fitness_coverage: live
  entries per cell), Tensors with rows along +y flipped so north is up;
- every tick, whatever the stride (:mod:`mjswarm.record.rerun_events`): ``events/auction``
  and ``robots/<id>/auction/sent`` / ``received`` (every allocation packet with its Table 3-5
  fields), ``events/tasks`` (§4.1), ``events/run`` at the end; ``events/tipped`` (a robot tipped
  over, ``mjswarm.tipping``).

Reproducibility: the recording id is derived from the scenario name and seed, the recording
properties (wall-clock start time) and the ``log_time`` timeline are not written, and chunks
are flushed by size, never by a wall-clock tick. Rerun still gives every chunk a fresh id, so
two recordings of one seed are equal under ``rerun rrd compare``, not byte for byte.
Nothing is sent over the network unless a viewer is asked for (:mod:`mjswarm.record.rerun_viewer`:
loopback only, every wait bounded; a viewer that is not there is a note, not a hang).
"""

from __future__ import annotations

import datetime
import os
import shutil
import sys
import uuid
from collections import deque
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import rerun as rr

from mjswarm.perceptions import Perceptions
from mjswarm.record.force_colors import behavior_rgb
from mjswarm.record.rerun_columns import Columns
from mjswarm.record.rerun_events import add_auction, add_task_events, describe_message
from mjswarm.record.rerun_scenery import log_scenery, rgba8, xyzw
from mjswarm.record.rerun_viewer import FLUSH_TIMEOUT, ViewerAddress, reach_viewer
from mjswarm.record.run_log import (
    STATE_RGBA,
    TASK_RGBA,
    VisitMap,
    robot_states,
    task_sources,
    tasks_completed,
)
from mjswarm.robot import CHASSIS_HALF_EXTENTS

if TYPE_CHECKING:
    from mjswarm.run_records import RunResult, TickRecord
    from mjswarm.sim import Simulation

__all__ = ["RerunRecorder", "describe_message", "recording_id", "viewer_available"]

_NAMESPACE = uuid.UUID("6f1c5a52-1d1e-4c57-9d0b-6d6a7377726d")
_CHASSIS_Z = 0.05  # m, chassis box centre above the body origin (models/robots/diffdrive.xml)
FORCE_LIFT = 0.3  # m: force arrows start this high above the body origin
ROBOT_MAPS = ("coverage", "obstacle", "target", "fitness_coverage")  # controllers/maps.py
LIVE_FLUSH = 2.0  # s of sim time between sends when a viewer watches
FILE_FLUSH = 60.0  # s of sim time between sends to the file only


def recording_id(scenario_name: str, seed: int) -> str:
    """A fixed recording id for a scenario and seed (a UUIDv5)."""
    return str(uuid.uuid5(_NAMESPACE, f"{scenario_name}/seed={seed}"))


def viewer_available() -> bool:
    """True when a Rerun viewer could open here: the ``rerun`` binary and a display."""
    display = sys.platform in ("darwin", "win32") or bool(
        os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")
    )
    here = Path(sys.executable).parent / "rerun"
    return display and (here.exists() or shutil.which("rerun") is not None)


class RerunRecorder:
    """Recorder that writes a Rerun recording to ``path`` and/or streams it to a viewer
    (``spawn``: one it starts, or already on 127.0.0.1:9876; ``connect``: a running one).

    ``every`` control ticks between logged poses, forces, sensing and series (events are
    logged every tick); ``trail_length`` s of path shown per robot, refreshed every
    ``trail_every`` s; ``coverage_every`` s between map tensors; ``force_scale`` m of arrow per
    unit of potential-field force (the brain's are ~20-130 units: arrows of 2-13 m); buffered
    rows are sent every ``flush_every`` s (default: ``LIVE_FLUSH`` s when streaming to a
    viewer, else ``FILE_FLUSH`` s: every send is one chunk per entity, and each chunk's schema
    and metadata cost about a kilobyte in the file).
    """

    def __init__(
        self,
        path: Path | str | None,
        spawn: bool = False,
        *,
        connect: ViewerAddress | None = None,
        every: int = 1,
        trail_length: float = 60.0,
        trail_every: float = 1.0,
        coverage_every: float = 10.0,
        force_scale: float = 0.1,
        flush_every: float | None = None,
    ) -> None:
        if path is None and not spawn and connect is None:
            raise ValueError("expected a file path, a viewer (spawn or connect), or both")
        if every < 1:
            raise ValueError(f"expected every >= 1 control tick, got {every}")
        self.path = None if path is None else Path(path)
        self.spawn = spawn
        self.connect = connect
        self.every = int(every)
        self.trail_length = trail_length
        self.trail_every = trail_every
        self.coverage_every = coverage_every
        self.force_scale = force_scale
        self.flush_every = flush_every
        self.rec: rr.RecordingStream | None = None
        self.viewer: ViewerAddress | None = None  # where the stream goes live, if anywhere
        self.notes: list[str] = []  # what could not be done (no viewer), for the caller

    # -- setup ------------------------------------------------------------------------------
    def _open(self, sim: Simulation) -> rr.RecordingStream | None:
        """The recording stream with its sinks, or None when there is nowhere to send it."""
        batcher = rr.ChunkBatcherConfig(
            flush_tick=datetime.timedelta(days=365), flush_num_bytes=1 << 20
        )
        rec = rr.RecordingStream(
            "mjswarm",
            recording_id=recording_id(sim.scenario.name, sim.scenario.run.seed),
            send_properties=False,
            batcher_config=batcher,
        )
        rec.set_log_time_enabled(False)
        rec.set_log_tick_enabled(False)
        only = f"; recording to {self.path} only" if self.path else "; nothing recorded"
        if self.connect is None and self.spawn and not viewer_available():
            self.notes.append(
                "no Rerun viewer available here (no display or no rerun binary)" + only
            )
        else:
            self.viewer, warning = reach_viewer(self.spawn, self.connect)
            if warning:
                self.notes.append(warning + only)
        if self.path is not None:
            self.path.parent.mkdir(parents=True, exist_ok=True)
        if self.viewer is not None:  # the file first: a viewer failing later cannot stop it
            sinks = [rr.FileSink(str(self.path))] if self.path else []
            rec.set_sinks(*sinks, rr.GrpcSink(self.viewer.url))
        elif self.path is not None:
            rec.save(self.path)
        else:
            return None
        return rec

    def on_start(self, sim: Simulation) -> None:
        self.rec = self._open(sim)
        if self.rec is None:
            return
        n = sim.n
        self._cols = Columns(sim.dt)
        self._tick = sim.tick
        self._trail_k = max(1, round(self.trail_every / sim.dt))
        self._coverage_k = max(1, round(self.coverage_every / sim.dt))
        flush = self.flush_every or (LIVE_FLUSH if self.viewer is not None else FILE_FLUSH)
        self._flush_k = max(1, round(flush / sim.dt))
        self._trail: deque[np.ndarray] = deque(
            maxlen=max(2, round(self.trail_length / self.trail_every) + 1)
        )
        self._states: list[str | None] = [None] * n
        self._force_names: list[list[str]] = [[] for _ in range(n)]
        self._tasks_shown: tuple = ()
        self._links_shown = False
        self._visits = VisitMap.for_sim(sim)
        log_scenery(self.rec, sim)
        self._set_time(sim.tick, sim.time)
        state = sim.backend.state()
        self._visits.update(sim.tick, state.position)
        self._add_poses(sim)
        self._log_states(sim, [])
        self._trail.append(state.position.copy())
        self._log_maps(sim)

    def _set_time(self, tick: int, t: float) -> None:
        self.rec.set_time("tick", sequence=tick)
        self.rec.set_time("sim_time", duration=t)

    # -- per tick ---------------------------------------------------------------------------
    def on_tick(self, sim: Simulation, tick: TickRecord) -> None:
        if self.rec is None:
            return
        k = self._tick = tick.tick
        self._set_time(k, tick.time)
        pos = tick.state.position
        self._visits.update(k, pos)
        add_auction(self._cols, k, [o.outbox for o in tick.outputs], sim.inboxes)
        add_task_events(self._cols, k, getattr(sim, "task_events", None) or ())
        for i in np.asarray(getattr(sim, "newly_tipped", ()), dtype=int).tolist():
            self.rec.log(
                "events/tipped",
                rr.TextLog(f"robot {i} tipped over (up_z {tick.state.up_z[i]:.2f})", level="WARN"),
            )
        if k % self.every == 0:
            self._add_poses(sim)
            self._log_states(sim, tick.outputs)
            self._add_sensing(tick)
            self._add_forces(sim, tick.outputs)
            self._log_tasks(sim)
            self._add_links(sim, pos)
            self._add_series(sim, tick)
        if k % self._trail_k == 0:
            self._trail.append(pos.copy())
            self._log_trails()
        if k % self._coverage_k == 0:
            self._log_maps(sim)
        if k % self._flush_k == 0:
            self._cols.send(self.rec)

    def _add_poses(self, sim: Simulation) -> None:
        body = sim.backend.body
        pos, quat = sim.data.xpos[body], xyzw(sim.data.xquat[body])
        for i in range(sim.n):
            self._cols.add(
                f"world/robots/{i}",
                rr.Transform3D,
                self._tick,
                translation=pos[i].copy(),
                quaternion=quat[i],
            )

    def _log_states(self, sim: Simulation, outputs: list) -> None:
        for i, state in enumerate(robot_states(sim, outputs)):
            if state == self._states[i]:
                continue
            self._states[i] = state
            self.rec.log(
                f"world/robots/{i}/chassis",
                rr.Boxes3D(
                    half_sizes=[CHASSIS_HALF_EXTENTS],
                    centers=[(0.0, 0.0, _CHASSIS_Z)],
                    colors=[rgba8(STATE_RGBA[state])],
                    labels=[f"{i} {state}"],
                    fill_mode="solid",
                ),
            )

    def _add_sensing(self, tick: TickRecord) -> None:
        hits = Perceptions.of(tick.perceptions).obstacle_points  # every robot's, in order
        self._cols.add("world/obstacle_hits", rr.Points3D, self._tick, ragged=True, positions=hits)

    def _add_forces(self, sim: Simulation, outputs: list) -> None:
        """Each robot's final and behavior forces, in its own frame (R^T f)."""
        rot = sim.data.xmat[sim.backend.body].reshape(-1, 3, 3)
        origin = np.array([[0.0, 0.0, FORCE_LIFT]])
        none = np.zeros((0, 3))
        for i, o in enumerate(outputs):
            forces = {"final": o.force, **o.behavior_forces}
            names = self._force_names[i]
            for name in sorted(forces):
                if name not in names:
                    names.append(name)
                    self.rec.log(
                        f"world/robots/{i}/forces/{name}",
                        rr.Arrows3D.from_fields(
                            colors=[behavior_rgb(name)], radii=0.05 if name == "final" else 0.03
                        ),
                        static=True,
                    )
            for name in names:  # an inactive behavior gets an empty batch: its arrow vanishes
                f = forces.get(name)
                if f is None:
                    origins, vectors = none, none
                else:
                    world = np.asarray(f, dtype=float)[:3] * self.force_scale
                    origins, vectors = origin, (rot[i].T @ world)[None]
                self._cols.add(
                    f"world/robots/{i}/forces/{name}",
                    rr.Arrows3D,
                    self._tick,
                    ragged=True,
                    origins=origins,
                    vectors=vectors,
                )

    def _log_tasks(self, sim: Simulation) -> None:
        shown = task_sources(sim)
        key = tuple((s.task_id, state, tuple(np.round(s.position, 3))) for s, state in shown)
        if key == self._tasks_shown:
            return
        self._tasks_shown = key
        self.rec.log(
            "world/tasks",
            rr.Points3D(
                np.array([s.position for s, _ in shown], dtype=float).reshape(-1, 3)
                + [0.0, 0.0, 0.5],
                colors=[rgba8(TASK_RGBA[state]) for _, state in shown],
                radii=0.6,
                labels=[
                    f"task {s.task_id} ({s.root_id}) κ={s.kappa} {state}" for s, state in shown
                ],
            ),
        )

    def _add_links(self, sim: Simulation, pos: np.ndarray) -> None:
        links = list(getattr(sim, "comm_links", None) or ())
        if not links and not self._links_shown:
            return
        self._links_shown = bool(links)
        lift = np.array([0.0, 0.0, 0.4])
        strips = [np.array([pos[a] + lift, pos[b] + lift]) for a, b in links]
        self._cols.add("world/comm_links", rr.LineStrips3D, self._tick, ragged=True, strips=strips)

    def _log_trails(self) -> None:
        trail = np.stack(self._trail, axis=1)  # (n, k, 3)
        for i in range(trail.shape[0]):
            col = rgba8(STATE_RGBA[self._states[i] or "free"])
            self.rec.log(f"world/trails/{i}", rr.LineStrips3D([trail[i]], colors=[col], radii=0.05))

    def _log_maps(self, sim: Simulation) -> None:
        """The team's coverage map and every robot's own maps (controllers with ``maps``)."""
        self.rec.log("maps/coverage", rr.Tensor(self._visits.counts.T[::-1], dim_names=("y", "x")))
        self._cols.add("swarm/coverage", rr.Scalars, self._tick, scalars=self._visits.coverage())
        for i, controller in enumerate(sim.controllers):
            maps = getattr(controller, "maps", None)
            for name in ROBOT_MAPS if maps is not None else ():
                grid = getattr(maps, name, None)
                if grid is not None:
                    self.rec.log(
                        f"robots/{i}/maps/{name}",
                        rr.Tensor(np.asarray(grid.counts).T[::-1], dim_names=("y", "x")),
                    )

    def _add_series(self, sim: Simulation, tick: TickRecord) -> None:
        speed = np.linalg.norm(tick.state.velocity[:, :2], axis=1)
        energy = np.asarray(sim.backend.energy, dtype=float)
        up_z = tick.state.up_z
        done = tasks_completed(sim)
        add, k = self._cols.add, self._tick
        for i, o in enumerate(tick.outputs):
            add(f"robots/{i}/speed", rr.Scalars, k, scalars=speed[i])
            add(f"robots/{i}/energy", rr.Scalars, k, scalars=energy[i])
            add(f"robots/{i}/up_z", rr.Scalars, k, scalars=float(up_z[i]))
            if done is not None:
                add(f"robots/{i}/tasks_completed", rr.Scalars, k, scalars=float(done[i]))
            for name, v in o.fitness.items():
                add(f"robots/{i}/fitness/{name}", rr.Scalars, k, scalars=float(v))
            for name, v in o.activity.items():
                add(f"robots/{i}/activity/{name}", rr.Scalars, k, scalars=float(v))

    # -- end --------------------------------------------------------------------------------
    def on_end(self, sim: Simulation, result: RunResult) -> None:
        if self.rec is None:
            return
        self._tick = sim.tick
        self._set_time(sim.tick, sim.time)
        self._log_maps(sim)
        self._cols.send(self.rec)
        level = "INFO" if result.status == "ok" else "ERROR"
        reason = f" ({result.reason})" if result.reason else ""
        self.rec.log(
            "events/run",
            rr.TextLog(
                f"run {result.status}: {result.sim_time:.1f} s simulated{reason}", level=level
            ),
        )
        try:
            self.rec.flush(timeout_sec=FLUSH_TIMEOUT)
        except RuntimeError as err:  # the viewer went away: the file sink is flushed first
            where = f"{self.viewer.host}:{self.viewer.port}" if self.viewer else "the viewer"
            kept = f"; {self.path} is complete" if self.path else ""
            self.notes.append(f"the Rerun viewer at {where} stopped answering ({err}){kept}")
        self.rec.disconnect()
        self.rec = None
