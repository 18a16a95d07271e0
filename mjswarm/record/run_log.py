"""The run log: a cheap recorder ``mjswarm run`` always attaches, so figures can be drawn later
from a finished run (``mjswarm plot RUN_DIR``) without repeating it.

Every ``stride`` s of simulated time it samples, per robot: speed (m/s), energy (J), distance
(m), allocation state (free / manager / worker / faulty), engaged (sub)task, the planner's
fitness terms, behavior/evaluator activity and tasks completed. Every tick it counts coverage-map
entries (thesis §3.2.3.5, Figs 22-23, 60: a cell's height is how many times robots were in it).
At the end it writes ``DIR/timeseries.npz`` (arrays) and ``DIR/timeseries.json`` (names, units,
what the run lacked), including the scenery figures need: region, terrain grid, obstacle
primitives, banned regions.

The vocabulary shared with the Rerun and video recorders lives here too: the state of a robot
and of a task source, and their colours.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from mjswarm.chunks import ChunkedArray, RaggedLog
from mjswarm.grid import GridSpec
from mjswarm.outputs import write_json_atomic, write_npz

if TYPE_CHECKING:
    from mjswarm.run_records import RunResult, TickRecord
    from mjswarm.sim import Simulation

# Robot allocation states (§4.2: free, manager, worker) plus faulty (§6.5.3), as codes in the npz.
ROBOT_STATES = ("free", "manager", "worker", "faulty")
STATE_RGBA = {
    "free": (0.55, 0.60, 0.70, 1.0),
    "manager": (0.95, 0.55, 0.10, 1.0),
    "worker": (0.20, 0.75, 0.30, 1.0),
    "faulty": (0.85, 0.10, 0.10, 1.0),
}
# Task-source states: a sequential subtask waiting for its predecessor (§4.1.4), ready but not
# executing, executing (its staff is present and progress accumulates).
TASK_STATES = ("waiting", "open", "executing")
TASK_RGBA = {
    "waiting": (0.60, 0.60, 0.60, 1.0),
    "open": (0.95, 0.85, 0.10, 1.0),
    "executing": (0.10, 0.80, 0.90, 1.0),
}
OBSTACLE_KINDS = ("box", "cylinder")


def faulty_mask(sim: Simulation) -> np.ndarray:
    """(n,) bool: robots the fault schedule has made faulty (``sim.faulty`` once faults exist;
    all False until then)."""
    mask = getattr(sim, "faulty", None)
    if mask is None:
        return np.zeros(sim.n, dtype=bool)
    return np.asarray(mask, dtype=bool).reshape(sim.n)


def robot_states(sim: Simulation, outputs: list) -> list[str]:
    """Each robot's state name: "faulty" when faulty, else its controller's role."""
    faulty = faulty_mask(sim)
    roles = [getattr(o, "role", "free") for o in outputs] if outputs else ["free"] * sim.n
    return [
        "faulty" if f else (r if r in STATE_RGBA else "free")
        for f, r in zip(faulty, roles, strict=True)
    ]


def task_sources(sim: Simulation) -> list[tuple[Any, str]]:
    """(source, state) for every task source not done (empty until tasks are configured)."""
    tasks = getattr(sim, "tasks", None)
    if tasks is None:
        return []
    out = []
    for src in tasks.sources():
        if not src.ready:
            state = "waiting"
        else:
            try:
                state = "executing" if tasks.progress(src.task_id) > 0 else "open"
            except (AttributeError, KeyError):
                state = "open"
        out.append((src, state))
    return out


def has_tasks(sim: Simulation) -> bool:
    """True when the run deploys tasks (a TaskManager with at least one task spec)."""
    tasks = getattr(sim, "tasks", None)
    if tasks is None:
        return False
    specs = getattr(getattr(tasks, "config", None), "specs", None)
    return True if specs is None else bool(specs)


def tasks_completed(sim: Simulation) -> np.ndarray | None:
    """(n,) tasks completed per robot so far, or None when the run has no tasks."""
    if not has_tasks(sim):
        return None
    tasks = sim.tasks
    done = np.asarray(getattr(tasks, "completed", ()), dtype=np.int64).ravel()
    out = np.zeros(sim.n, dtype=np.int64)
    out[: min(len(done), sim.n)] = done[: sim.n]
    return out


# Fig 60's sample coverage map has 81 cells (9 × 9) over the thesis's 100 m region at PSR = 10 m,
# and Table 7's coverages are multiples of 1/81: the figures' map uses that cell, 100/9 m, scaled
# with the primary-sensor range as §3.2.3.5's 2ρ·PSR is (docs/thesis-notes.md).
FIG60_CELL_PER_PSR = 10.0 / 9.0


def figure_grid(size: float, psr: float) -> GridSpec:
    """The team coverage map's grid: cells of ``FIG60_CELL_PER_PSR`` · PSR m (9 × 9 at 100 m)."""
    return GridSpec(size, FIG60_CELL_PER_PSR * psr)


class VisitMap:
    """Team coverage map on Fig 60's grid (:func:`figure_grid`, 9 × 9 cells on 100 m).

    Like each robot's own map (controllers/maps.py) it takes one entry per robot every
    ``period`` s (``maps.update_period``), so a cell's count, the height of Figs 22-23, is how
    many times robots were recorded in it; unlike theirs it has no timeout (TO_cov): it is the
    run's record, not a robot's memory.
    """

    def __init__(self, grid: GridSpec, period: float, dt: float) -> None:
        self.grid = grid
        self.counts = np.zeros((grid.cells, grid.cells), dtype=np.int64)  # [i along x, j along y]
        self._every = max(1, round(period / dt))

    @classmethod
    def for_sim(cls, sim: Simulation) -> VisitMap:
        """The map for a simulation's region, primary-sensor range and map update period."""
        sc = sim.scenario
        return cls(figure_grid(sc.world.size, sc.sensors.psr), sc.maps.update_period, sim.dt)

    def update(self, tick: int, positions: np.ndarray) -> None:
        """At a due ``tick``, add an entry for each robot at ``positions`` (n, ≥2) m."""
        if tick % self._every == 0:
            cells = self.grid.flat(np.asarray(positions, dtype=float)[:, :2])
            np.add.at(self.counts.reshape(-1), cells, 1)

    def coverage(self) -> float:
        """C = c_n / G_{M×M} (§6.2): fraction of cells with at least one entry."""
        return float(np.count_nonzero(self.counts)) / self.counts.size


def scenery_arrays(sim: Simulation) -> dict[str, np.ndarray]:
    """Region, terrain grid, obstacle primitives and banned regions as plain arrays (m, rad, s)."""
    world = sim.world
    prims = world.obstacles
    obstacles = np.array(
        [
            [
                OBSTACLE_KINDS.index(p.kind),
                p.center[0],
                p.center[1],
                p.half_size[0],
                p.half_size[1],
                p.yaw,
                p.height,
            ]
            for p in prims
        ],
        dtype=float,
    ).reshape(-1, 7)
    banned = np.array(
        [[*b.rect, b.start, b.stop] for b in sim.scenario.world.banned], dtype=float
    ).reshape(-1, 6)
    return {
        "region": np.asarray(world.region, dtype=float),
        "terrain_region": np.asarray(world.terrain.region, dtype=float),
        "terrain_heights": np.asarray(world.terrain.heights, dtype=float),
        "obstacles": obstacles,
        "banned": banned,
        "primary_type": np.array([r.primary_type for r in world.robots], dtype=np.int64),
    }


class RunLog:
    """Recorder writing ``out/timeseries.npz`` and ``out/timeseries.json`` at the end of a run.

    ``stride`` s of simulated time between samples (rounded to whole control ticks);
    ``map_every`` s between coverage-map snapshots.
    """

    def __init__(self, out: Path | str, stride: float = 1.0, map_every: float = 60.0) -> None:
        self.out = Path(out)
        self.stride = stride
        self.map_every = map_every

    # -- Recorder protocol ------------------------------------------------------------------
    def on_start(self, sim: Simulation) -> None:
        self._every = max(1, round(self.stride / sim.dt))
        self._map_every = max(1, round(self.map_every / sim.dt))
        self._visits = VisitMap.for_sim(sim)
        self._visits.update(sim.tick, sim.backend.state().position)
        n = sim.n
        self._t = ChunkedArray((), float)
        self._cols = {k: ChunkedArray((n,), float) for k in ("speed", "energy", "distance")}
        self._cols["state"] = ChunkedArray((n,), np.int8)
        self._cols["engaged"] = ChunkedArray((n,), np.int64)
        self._tasks = ChunkedArray((n,), np.int64)
        self._fitness = RaggedLog(n)
        self._activity = RaggedLog(n)
        self._coverage = ChunkedArray((), float)
        self._snap_t = ChunkedArray((), float)
        self._snaps = ChunkedArray(self._visits.counts.shape, np.int64)
        self._task_rows = ChunkedArray((8,), float)
        self.out.mkdir(parents=True, exist_ok=True)
        for rec in self._records():  # samples go to disk block by block: memory flat in time
            rec.spill_to(self.out)
        self._snap_t.append(sim.time)
        self._snaps.append(self._visits.counts)
        self._last: TickRecord | None = None
        self._last_sampled = -1
        self._last_snap_t = sim.time

    def _records(self) -> list[ChunkedArray | RaggedLog]:
        return [
            self._t,
            *self._cols.values(),
            self._tasks,
            self._fitness,
            self._activity,
            self._coverage,
            self._snap_t,
            self._snaps,
            self._task_rows,
        ]

    @property
    def memory_bytes(self) -> int:
        """Bytes of samples held in memory (spilled: one block per record, whatever the run's
        length; see :mod:`mjswarm.chunks`)."""
        return sum(rec.memory_bytes for rec in self._records())

    def on_tick(self, sim: Simulation, tick: TickRecord) -> None:
        self._visits.update(tick.tick, tick.state.position)
        self._last = tick
        if tick.tick % self._every == 0:
            self._sample(sim, tick)
        if tick.tick % self._map_every == 0:
            self._snapshot(tick.time)

    def _snapshot(self, t: float) -> None:
        self._snap_t.append(t)
        self._snaps.append(self._visits.counts)
        self._last_snap_t = t

    def on_end(self, sim: Simulation, result: RunResult) -> None:
        if self._last is not None and self._last_sampled != self._last.tick:
            self._sample(sim, self._last)
        if self._last_snap_t != sim.time:
            self._snapshot(sim.time)
        self.write(sim)

    # -- sampling ---------------------------------------------------------------------------
    def _sample(self, sim: Simulation, tick: TickRecord) -> None:
        self._last_sampled = tick.tick
        outputs = tick.outputs
        self._t.append(tick.time)
        c = self._cols
        c["speed"].append(np.linalg.norm(tick.state.velocity[:, :2], axis=1))
        c["energy"].append(np.asarray(sim.backend.energy, dtype=float).copy())
        c["distance"].append(np.asarray(sim.distance, dtype=float).copy())
        c["state"].append(
            np.array([ROBOT_STATES.index(s) for s in robot_states(sim, outputs)], dtype=np.int8)
        )
        c["engaged"].append(
            np.array(
                [-1 if o.engaged_task is None else o.engaged_task for o in outputs], dtype=np.int64
            )
        )
        self._fitness.append([o.fitness for o in outputs])
        self._activity.append([o.activity for o in outputs])
        done = tasks_completed(sim)
        if done is not None:
            self._tasks.append(done)
        self._coverage.append(self._visits.coverage())
        rows = [
            (
                tick.time,
                src.task_id,
                src.root_id,
                *src.position,
                TASK_STATES.index(state),
                src.kappa,
            )
            for src, state in task_sources(sim)
        ]
        if rows:
            self._task_rows.extend(rows)

    # -- output -----------------------------------------------------------------------------
    def arrays(self, sim: Simulation) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        """The npz arrays and the JSON description of what was recorded."""
        records, meta = self.records(sim)
        return {k: np.asarray(v) for k, v in records.items()}, meta

    def records(
        self, sim: Simulation
    ) -> tuple[dict[str, np.ndarray | ChunkedArray | RaggedLog], dict[str, Any]]:
        """Like :meth:`arrays`, the long records left as they were recorded (in blocks)."""
        arrays: dict[str, np.ndarray | ChunkedArray | RaggedLog] = {"time": self._t}
        arrays.update(self._cols)
        arrays["fitness"] = self._fitness
        arrays["activity"] = self._activity
        fitness_names, activity_names = list(self._fitness.names), list(self._activity.names)
        arrays["coverage"] = self._coverage
        arrays["coverage_visits"] = self._visits.counts.copy()
        arrays["coverage_snapshot_time"] = self._snap_t
        arrays["coverage_snapshots"] = self._snaps
        arrays["coverage_cell"] = np.array(self._visits.grid.cell)
        lacks = []
        if len(self._tasks):
            arrays["tasks_completed"] = self._tasks
        else:
            lacks.append("tasks_completed")
        if not fitness_names:
            lacks.append("fitness")
        if not activity_names:
            lacks.append("activity")
        arrays["task_samples"] = self._task_rows
        arrays.update(scenery_arrays(sim))
        meta = {
            "scenario": sim.scenario.name,
            "seed": sim.scenario.run.seed,
            "n_robots": sim.n,
            "stride_s": self._every * sim.dt,
            "psr_m": sim.scenario.sensors.psr,
            "robot_states": list(ROBOT_STATES),
            "task_states": list(TASK_STATES),
            "obstacle_kinds": list(OBSTACLE_KINDS),
            "fitness_terms": fitness_names,
            "activity_names": activity_names,
            "lacks": lacks,
            "columns": {
                "time": "s, (T,)",
                "speed": "m/s, (T, n)",
                "energy": "J, (T, n)",
                "distance": "m, (T, n)",
                "state": "index into robot_states, (T, n)",
                "engaged": "(sub)task id or -1, (T, n)",
                "fitness": "(T, n, len(fitness_terms)), NaN where absent",
                "activity": "(T, n, len(activity_names)), NaN where absent",
                "tasks_completed": "(T, n)",
                "coverage": "team coverage C in [0, 1], (T,)",
                "coverage_visits": "visits per cell [i along x, j along y], (M, M)",
                "coverage_snapshots": "(S, M, M) at coverage_snapshot_time (S,) s",
                "coverage_cell": "m",
                "task_samples": "(K, 8): t, task_id, root_id, x, y, z, state, kappa",
                "obstacles": "(k, 7): kind, cx, cy, hx, hy, yaw rad, height",
                "banned": "(b, 6): x0, y0, x1, y1, start, stop",
                "region": "x0, y0, x1, y1 m",
                "terrain_heights": "m over terrain_region",
            },
        }
        return arrays, meta

    def write(self, sim: Simulation) -> None:
        """Write ``timeseries.npz`` and ``timeseries.json``, each atomically."""
        records, meta = self.records(sim)
        self.out.mkdir(parents=True, exist_ok=True)
        write_npz(self.out / "timeseries.npz", records)
        write_json_atomic(self.out / "timeseries.json", _jsonable(meta))


def _jsonable(obj: Any) -> Any:
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    if isinstance(obj, dict):
        return {k: _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_jsonable(v) for v in obj]
    return obj


def load_run_log(run_dir: Path | str) -> tuple[dict[str, np.ndarray], dict[str, Any]] | None:
    """The arrays and description written by :class:`RunLog`, or None when the run has none."""
    run_dir = Path(run_dir)
    npz, js = run_dir / "timeseries.npz", run_dir / "timeseries.json"
    if not npz.is_file() or not js.is_file():
        return None
    with np.load(npz) as data:
        arrays = {k: data[k] for k in data.files}
    return arrays, json.loads(js.read_text())
