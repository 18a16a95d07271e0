"""Rerun recording of a run (``mjswarm run ... --rerun FILE.rrd [--rerun-spawn]``).

Entity layout (metres, world frame, z up; timelines ``sim_time`` (duration, s) and ``tick``):

- static scenery: ``world/terrain`` (Mesh3D of the height grid), ``world/obstacles/boxes`` and
  ``world/obstacles/cylinders`` (the compiled geoms), ``world/region``, ``world/banned``;
- per tick (buffered and sent every ``flush_every`` s of sim time): ``world/robots/<id>`` pose
  (Transform3D), ``.../chassis`` box coloured by state (free, manager, worker, faulty),
  ``.../primary_range`` the primary-sensor range ring;
  ``world/trails/<id>``; ``world/obstacle_hits`` (obstacle-sensor hit points);
  ``world/forces/final`` and ``world/forces/<behavior>`` arrows; ``world/tasks`` markers
  coloured by state; ``world/comm_links`` of the tick;
- time series: ``robots/<id>/speed`` (m/s), ``energy`` (J), ``up_z`` (the z component of the
  chassis up axis: 1 upright, < 0 upside down), ``tasks_completed``,
  ``fitness/<term>``, ``activity/<name>``; ``swarm/coverage``; ``maps/coverage`` (Tensor of
  coverage-map visits, rows along +y flipped so north is up) every ``coverage_every`` s;
- ``events/auction``: TextLog of the allocation packets robots send (§4.2.2, Tables 3-5 and
  §4.2.2.5): TRP sent, response, acknowledge, arrival, execute, release, failure;
  ``events/tasks``: task spawn, progress, complete, restart and timeout events (§4.1);
  ``events/tipped``: a robot tipped over (``mjswarm.tipping``).

Reproducibility: the recording id is derived from the scenario name and seed, the recording
properties (wall-clock start time) and the ``log_time`` timeline are not written, and chunks
are flushed by size, never by a wall-clock tick. Rerun still gives every chunk a fresh id, so
two recordings of one seed are equal under ``rerun rrd compare``, not byte for byte.
Nothing is sent over the network and no viewer starts unless ``spawn`` is asked for.
"""

from __future__ import annotations

import dataclasses
import datetime
import os
import shutil
import sys
import uuid
from collections import deque
from pathlib import Path
from typing import TYPE_CHECKING

import mujoco
import numpy as np
import rerun as rr

from mjswarm.messages import Message, PacketKind, ReleaseReason, ReportStatus
from mjswarm.record.run_log import (
    STATE_RGBA,
    TASK_RGBA,
    VisitMap,
    robot_states,
    task_sources,
    tasks_completed,
)
from mjswarm.robot import CHASSIS_HALF_EXTENTS, ROLE_RGBA

if TYPE_CHECKING:
    from mjswarm.sim import RunResult, Simulation, TickRecord

_NAMESPACE = uuid.UUID("6f1c5a52-1d1e-4c57-9d0b-6d6a7377726d")
_RING_POINTS = 49
_CHASSIS_Z = 0.05  # m, chassis box centre above the body origin (models/robots/diffdrive.xml)


def _rgba8(rgba: tuple[float, ...]) -> tuple[int, ...]:
    return tuple(int(round(255 * c)) for c in rgba)


def _xyzw(wxyz: np.ndarray) -> np.ndarray:
    """MuJoCo (w, x, y, z) quaternions (..., 4) → Rerun (x, y, z, w)."""
    return np.asarray(wxyz)[..., [1, 2, 3, 0]]


def recording_id(scenario_name: str, seed: int) -> str:
    """A fixed recording id for a scenario and seed (a UUIDv5)."""
    return str(uuid.uuid5(_NAMESPACE, f"{scenario_name}/seed={seed}"))


def viewer_available() -> bool:
    """True when a Rerun viewer could open here: the ``rerun`` binary and a display."""
    display = sys.platform in ("darwin", "win32") or bool(
        os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")
    )
    return display and shutil.which("rerun") is not None


def _fmt(v: object) -> str:
    if isinstance(v, float):
        return f"{v:.4g}"
    if isinstance(v, tuple):
        return "(" + ", ".join(_fmt(x) for x in v) + ")"
    return str(v)


def describe_message(msg: Message) -> tuple[str, str] | None:
    """(text, level) of one allocation message for the auction log, None when not a packet."""
    packet = msg.packet()
    if packet is None:
        return None
    kind = packet.KIND
    level = "INFO"
    if kind == PacketKind.REQUEST:
        label = "TRP sent"
    elif kind == PacketKind.RESPONSE:
        label = "response"
    elif kind == PacketKind.ACKNOWLEDGE:
        label = "acknowledge"
    elif kind == PacketKind.INFORM:
        label = "arrival"
    elif kind == PacketKind.EXECUTE:
        label = "execute"
    elif kind == PacketKind.REPORT:
        failed = packet.status == ReportStatus.ERROR
        label, level = ("failure", "ERROR") if failed else ("report", "DEBUG")
    else:  # RELEASE
        reason = ReleaseReason(packet.reason)
        label, level = {
            ReleaseReason.ERROR: ("failure", "ERROR"),
            ReleaseReason.TIMEOUT: ("release", "WARN"),
        }.get(reason, ("release", "INFO"))
        label = f"{label} ({reason.name.lower()})"
    to = "all" if msg.robot_id < 0 else f"robot {msg.robot_id}"
    fields = " ".join(
        f"{f.name}={_fmt(getattr(packet, f.name))}" for f in dataclasses.fields(packet)
    )
    return f"{label}: robot {msg.sender} → {to} [{type(packet).__name__}] {fields}", level


class _Columns:
    """Rows of entities buffered per tick and sent with one ``send_columns`` per entity, which
    costs far less than one ``log`` call per entity per tick. ``ragged`` entities hold a
    batch (possibly empty) per tick; the others one instance per row (rows may share a tick)."""

    def __init__(self, dt: float) -> None:
        self.dt = dt
        self.rows: dict[str, tuple[type, bool, list[int], dict[str, list]]] = {}

    def add(
        self, path: str, archetype: type, tick: int, ragged: bool = False, **fields: object
    ) -> None:
        entry = self.rows.get(path)
        if entry is None:
            entry = self.rows[path] = (archetype, ragged, [], {k: [] for k in fields})
        entry[2].append(tick)
        for k, v in fields.items():
            entry[3][k].append(v)

    def send(self, rec: rr.RecordingStream) -> None:
        for path, (archetype, ragged, ticks, fields) in self.rows.items():
            if not ticks:
                continue
            t = np.asarray(ticks, dtype=np.int64)
            if ragged:
                lengths = [len(v) for v in next(iter(fields.values()))]
                joined = {
                    k: [x for row in v for x in row]
                    if isinstance(v[0], list)
                    else np.concatenate(v)
                    for k, v in fields.items()
                }
                columns = archetype.columns(**joined).partition(lengths)
            else:
                columns = archetype.columns(**{k: np.asarray(v) for k, v in fields.items()})
            rec.send_columns(
                path,
                indexes=[
                    rr.TimeColumn("tick", sequence=t),
                    rr.TimeColumn("sim_time", duration=t * self.dt),
                ],
                columns=columns,
            )
            ticks.clear()
            for v in fields.values():
                v.clear()


_FORCE_RGBA = (
    (230, 80, 80),
    (80, 200, 120),
    (90, 140, 240),
    (240, 200, 60),
    (200, 100, 220),
    (60, 210, 210),
    (250, 150, 80),
    (160, 160, 160),
)


class RerunRecorder:
    """Recorder that writes a Rerun recording to ``path`` and/or a spawned viewer.

    ``trail_length`` s of path shown per robot, refreshed every ``trail_every`` s;
    ``coverage_every`` s between coverage-map tensors; ``force_scale`` m of arrow per unit of
    potential-field force; per-tick data is buffered and sent every ``flush_every`` s.
    """

    def __init__(
        self,
        path: Path | str | None,
        spawn: bool = False,
        *,
        trail_length: float = 60.0,
        trail_every: float = 1.0,
        coverage_every: float = 10.0,
        force_scale: float = 1.0,
        flush_every: float = 5.0,
    ) -> None:
        if path is None and not spawn:
            raise ValueError("expected a file path, spawn=True, or both")
        self.path = None if path is None else Path(path)
        self.spawn = spawn
        self.trail_length = trail_length
        self.trail_every = trail_every
        self.coverage_every = coverage_every
        self.force_scale = force_scale
        self.flush_every = flush_every
        self.rec: rr.RecordingStream | None = None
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
        spawn = self.spawn and viewer_available()
        if self.spawn and not spawn:
            self.notes.append(
                "no Rerun viewer available here (no display or no rerun binary)"
                + (f"; recording to {self.path} only" if self.path else "; nothing recorded")
            )
        if self.path is not None:
            self.path.parent.mkdir(parents=True, exist_ok=True)
        if spawn:
            rec.spawn(connect=False)
            rec.set_sinks(rr.GrpcSink(), *([rr.FileSink(str(self.path))] if self.path else []))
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
        self._cols = _Columns(sim.dt)
        self._tick = sim.tick
        self._trail_k = max(1, round(self.trail_every / sim.dt))
        self._coverage_k = max(1, round(self.coverage_every / sim.dt))
        self._flush_k = max(1, round(self.flush_every / sim.dt))
        self._trail: deque[np.ndarray] = deque(
            maxlen=max(2, round(self.trail_length / self.trail_every) + 1)
        )
        self._states: list[str | None] = [None] * n
        self._force_names: list[str] = []
        self._tasks_shown: tuple = ()
        self._links_shown = False
        self._visits = VisitMap.for_sim(sim)
        self._log_scenery(sim)
        self._set_time(sim.tick, sim.time)
        state = sim.backend.state()
        self._visits.update(sim.tick, state.position)
        self._add_poses(sim)
        self._log_states(sim, [])
        self._trail.append(state.position.copy())
        self._log_coverage()

    def _set_time(self, tick: int, t: float) -> None:
        self.rec.set_time("tick", sequence=tick)
        self.rec.set_time("sim_time", duration=t)

    def _log_scenery(self, sim: Simulation) -> None:
        rec = self.rec
        terrain = sim.world.terrain
        h = terrain.heights
        nrow, ncol = h.shape
        x0, y0, x1, y1 = terrain.region
        gx, gy = np.meshgrid(np.linspace(x0, x1, ncol), np.linspace(y0, y1, nrow))
        verts = np.column_stack([gx.ravel(), gy.ravel(), h.ravel()])
        idx = np.arange(nrow * ncol).reshape(nrow, ncol)
        a, b, c, d = (
            idx[:-1, :-1].ravel(),
            idx[:-1, 1:].ravel(),
            idx[1:, :-1].ravel(),
            idx[1:, 1:].ravel(),
        )
        tris = np.concatenate([np.column_stack([a, b, d]), np.column_stack([a, d, c])])
        dzdy, dzdx = np.gradient(h, terrain.dy, terrain.dx)
        normals = np.column_stack([-dzdx.ravel(), -dzdy.ravel(), np.ones(h.size)])
        normals /= np.linalg.norm(normals, axis=1, keepdims=True)
        span = terrain.zmax - terrain.zmin
        s = (h.ravel() - terrain.zmin) / span if span > 0 else np.zeros(h.size)
        low, high = np.array([0.42, 0.50, 0.32]), np.array([0.60, 0.52, 0.40])
        colors = np.clip((low + s[:, None] * (high - low)) * 255, 0, 255).astype(np.uint8)
        rec.log(
            "world/terrain",
            rr.Mesh3D(
                vertex_positions=verts,
                triangle_indices=tris,
                vertex_normals=normals,
                vertex_colors=colors,
            ),
            static=True,
        )
        self._log_obstacles(sim)
        rx0, ry0, rx1, ry1 = sim.world.region
        z = terrain.zmin + 0.05
        outline = [[rx0, ry0, z], [rx1, ry0, z], [rx1, ry1, z], [rx0, ry1, z], [rx0, ry0, z]]
        rec.log(
            "world/region",
            rr.LineStrips3D([outline], colors=[(255, 255, 255)], radii=0.1),
            static=True,
        )
        banned = sim.scenario.world.banned
        if banned:
            rec.log(
                "world/banned",
                rr.Boxes3D(
                    mins=[(b.rect[0], b.rect[1], terrain.zmin) for b in banned],
                    sizes=[
                        (b.rect[2] - b.rect[0], b.rect[3] - b.rect[1], span + 0.3) for b in banned
                    ],
                    labels=[f"banned {b.start:g}–{b.stop:g} s" for b in banned],
                    colors=[(220, 40, 40, 80)],
                    fill_mode="solid",
                ),
                static=True,
            )
        ang = np.linspace(0.0, 2 * np.pi, _RING_POINTS)
        psr = sim.scenario.sensors.psr
        ring = np.column_stack([psr * np.cos(ang), psr * np.sin(ang), np.zeros_like(ang)])
        for i, spec in enumerate(sim.world.robots):
            col = _rgba8(ROLE_RGBA[spec.primary_type % len(ROLE_RGBA)])
            rec.log(
                f"world/robots/{i}/primary_range",
                rr.LineStrips3D([ring], colors=[col], radii=0.03),
                static=True,
            )
        rec.log(
            "world/obstacle_hits",
            rr.Points3D.from_fields(colors=[(255, 60, 60)], radii=0.06),
            static=True,
        )
        rec.log(
            "world/forces/final",
            rr.Arrows3D.from_fields(colors=[(255, 255, 255)], radii=0.05),
            static=True,
        )
        rec.log(
            "world/comm_links",
            rr.LineStrips3D.from_fields(colors=[(120, 200, 255)], radii=0.04),
            static=True,
        )

    def _log_obstacles(self, sim: Simulation) -> None:
        m = sim.model
        boxes, cyls = [], []
        for k in range(len(sim.world.obstacles)):
            try:
                g = m.geom(f"obstacle_{k}").id
            except KeyError:
                continue
            quat = np.zeros(4)
            mujoco.mju_mat2Quat(
                quat, sim.data.geom_xmat[g]
            )  # world pose: obstacles sit in static bodies
            row = (sim.data.geom_xpos[g].copy(), m.geom_size[g].copy(), _xyzw(quat))
            (boxes if int(m.geom_type[g]) == mujoco.mjtGeom.mjGEOM_BOX else cyls).append(row)
        col = (140, 115, 90)
        if boxes:
            self.rec.log(
                "world/obstacles/boxes",
                rr.Boxes3D(
                    centers=[b[0] for b in boxes],
                    half_sizes=[b[1] for b in boxes],
                    quaternions=[rr.Quaternion(xyzw=b[2]) for b in boxes],
                    colors=[col],
                    fill_mode="solid",
                ),
                static=True,
            )
        if cyls:
            self.rec.log(
                "world/obstacles/cylinders",
                rr.Cylinders3D(
                    centers=[c[0] for c in cyls],
                    radii=[c[1][0] for c in cyls],
                    lengths=[2 * c[1][1] for c in cyls],
                    colors=[col],
                    fill_mode="solid",
                ),
                static=True,
            )

    # -- per tick ---------------------------------------------------------------------------
    def on_tick(self, sim: Simulation, tick: TickRecord) -> None:
        if self.rec is None:
            return
        self._tick = tick.tick
        self._set_time(tick.tick, tick.time)
        pos = tick.state.position
        self._visits.update(tick.tick, pos)
        self._add_poses(sim)
        self._log_states(sim, tick.outputs)
        self._add_sensing(tick)
        self._add_forces(pos, tick.outputs)
        self._log_tasks(sim)
        self._add_links(sim, pos)
        self._add_auction(tick.outputs)
        self._add_task_events(sim)
        self._add_series(sim, tick)
        if tick.tick % self._trail_k == 0:
            self._trail.append(pos.copy())
            self._log_trails()
        if tick.tick % self._coverage_k == 0:
            self._log_coverage()
        if tick.tick % self._flush_k == 0:
            self._cols.send(self.rec)

    def _add_poses(self, sim: Simulation) -> None:
        body = sim.backend.body
        pos, quat = sim.data.xpos[body], _xyzw(sim.data.xquat[body])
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
                    colors=[_rgba8(STATE_RGBA[state])],
                    labels=[f"{i} {state}"],
                    fill_mode="solid",
                ),
            )

    def _add_sensing(self, tick: TickRecord) -> None:
        pts = [np.asarray(p.obstacle_points, dtype=float).reshape(-1, 3) for p in tick.perceptions]
        hits = np.concatenate(pts) if pts else np.zeros((0, 3))
        self._cols.add("world/obstacle_hits", rr.Points3D, self._tick, ragged=True, positions=hits)

    def _add_forces(self, pos: np.ndarray, outputs: list) -> None:
        origin = pos + np.array([0.0, 0.0, 0.3])
        final = (
            np.array([np.asarray(o.force, dtype=float)[:3] for o in outputs]).reshape(-1, 3)
            * self.force_scale
        )
        self._cols.add(
            "world/forces/final",
            rr.Arrows3D,
            self._tick,
            ragged=True,
            origins=origin.copy(),
            vectors=final,
        )
        by_name: dict[str, tuple[list, list]] = {}
        for i, o in enumerate(outputs):
            for name, f in o.behavior_forces.items():
                origins, vectors = by_name.setdefault(name, ([], []))
                origins.append(origin[i])
                vectors.append(np.asarray(f, dtype=float)[:3] * self.force_scale)
        for name in sorted(by_name):
            if name not in self._force_names:
                self._force_names.append(name)
                col = _FORCE_RGBA[(len(self._force_names) - 1) % len(_FORCE_RGBA)]
                self.rec.log(
                    f"world/forces/{name}",
                    rr.Arrows3D.from_fields(colors=[col], radii=0.03),
                    static=True,
                )
        for (
            name
        ) in self._force_names:  # an inactive behavior gets an empty batch: its arrows vanish
            origins, vectors = by_name.get(name, ([], []))
            self._cols.add(
                f"world/forces/{name}",
                rr.Arrows3D,
                self._tick,
                ragged=True,
                origins=np.reshape(origins, (-1, 3)),
                vectors=np.reshape(vectors, (-1, 3)),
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
                colors=[_rgba8(TASK_RGBA[state]) for _, state in shown],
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

    def _add_auction(self, outputs: list) -> None:
        for o in outputs:
            for msg in o.outbox:
                described = describe_message(msg) if isinstance(msg, Message) else None
                if described is not None:
                    self._cols.add(
                        "events/auction",
                        rr.TextLog,
                        self._tick,
                        text=described[0],
                        level=described[1],
                    )

    def _add_task_events(self, sim: Simulation) -> None:
        for e in getattr(sim, "task_events", None) or ():
            robots = ", ".join(str(r) for r in e.robots)
            text = f"{e.kind}: task {e.task_id} (root {e.root_id}) robots [{robots}] progress {e.progress:.1f} s"
            level = "WARN" if e.kind in ("restart", "timeout") else "INFO"
            self._cols.add("events/tasks", rr.TextLog, self._tick, text=text, level=level)

    def _log_trails(self) -> None:
        trail = np.stack(self._trail, axis=1)  # (n, k, 3)
        for i in range(trail.shape[0]):
            col = _rgba8(STATE_RGBA[self._states[i] or "free"])
            self.rec.log(f"world/trails/{i}", rr.LineStrips3D([trail[i]], colors=[col], radii=0.05))

    def _log_coverage(self) -> None:
        self.rec.log("maps/coverage", rr.Tensor(self._visits.counts.T[::-1], dim_names=("y", "x")))
        self._cols.add("swarm/coverage", rr.Scalars, self._tick, scalars=self._visits.coverage())

    def _add_series(self, sim: Simulation, tick: TickRecord) -> None:
        speed = np.linalg.norm(tick.state.velocity[:, :2], axis=1)
        energy = np.asarray(sim.backend.energy, dtype=float)
        up_z = tick.state.up_z
        done = tasks_completed(sim)
        add, k = self._cols.add, self._tick
        for i in np.asarray(getattr(sim, "newly_tipped", ()), dtype=int).tolist():
            self.rec.log(
                "events/tipped",
                rr.TextLog(f"robot {i} tipped over (up_z {up_z[i]:.2f})", level="WARN"),
            )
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
        self._log_coverage()
        self._cols.send(self.rec)
        level = "INFO" if result.status == "ok" else "ERROR"
        reason = f" ({result.reason})" if result.reason else ""
        self.rec.log(
            "events/run",
            rr.TextLog(
                f"run {result.status}: {result.sim_time:.1f} s simulated{reason}", level=level
            ),
        )
        self.rec.flush()
        self.rec.disconnect()
        self.rec = None
