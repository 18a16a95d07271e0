"""Benchmark suite (``mjswarm bench``, ``python -m mjswarm.bench``; results in BENCHMARKS.md).

For each robot count and dynamics backend, one case in a fresh process (so peak memory is the
case's own) in the thesis's 100 × 100 m region with 10.5 % obstacles (§6.5.1.2). The obstacle
field is the same for every robot count (generated once from ``BENCH_OBSTACLE_SEED``), so
only the number of robots changes between cases. In that process the same compiled model is
advanced twice from the same initial state:

- *raw*: the backend alone with constant wheel commands, no sensing or controllers
  (``mj_step`` for ``mujoco``; ``KinematicBackend.advance`` for ``kinematic``);
- *full*: the simulation loop (sensing, controllers, accounting, the backend).

Their ratio ``overhead_ratio`` (full/raw wall time) is the cost of everything above physics.
Rates are robot-seconds simulated per wall-second on one core (each case is one
single-threaded process); the ``*_cpu_*`` fields are the same per CPU second of the process,
and the per-phase costs (``sense_us_per_robot_tick`` …) are CPU time, so that other work on a
shared machine inflates neither (``load_average`` records how busy it was).

``--fixed-density`` grows each case's region with its swarm, so that large swarms fit (the
world build and compile times, ``world_s`` and ``compile_s``, are what it measures best). The
module is ~420 lines: the case, its fields, the table and the options are one job; the sweep
lives in ``mjswarm.sweep_bench``.
"""

from __future__ import annotations

import argparse
import copy
import dataclasses
import json
import math
import multiprocessing as mp
import os
import platform
import resource
import sys
import time
from collections.abc import Sequence
from functools import cache
from typing import Any

import numpy as np

from mjswarm.scenario import ObstaclesConfig, ObstacleSpec, default_scenario
from mjswarm.sweep_bench import format_sweep, sweep_case
from mjswarm.world.obstacle_field import generate_obstacles

# mujoco and the modules that load it (mjswarm.sim, mjswarm.kinematic) are imported where used:
# `mjswarm` imports this module to build its parser, before `run --video` picks MUJOCO_GL.

BENCH_DENSITY = 0.105  # thesis §6.5.1.2 obstacle density
BENCH_OBSTACLE_SEED = 7
DEFAULT_ROBOTS = (5, 50, 200, 1000)
DEFAULT_DYNAMICS = ("mujoco", "kinematic")
# --fixed-density: robots per m² of 1,000 robots in the thesis's 100 × 100 m region
BENCH_ROBOTS_PER_M2 = 0.1
# The controller every robot runs: "behavior" is the scenario's real brain (controllers/brain.py:
# behaviors, coordination, auction); "waypoint" drives random waypoints (no brain cost: the
# registered "wander" controller).
BENCH_CONTROLLER = "behavior"
CONTROLLERS = ("behavior", "waypoint")
_REGISTERED = {"behavior": "behavior", "waypoint": "wander"}  # bench name -> controller.name
PHASES = ("detect", "decide", "deliver", "move", "account")
_ONE_THREAD = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")


@cache
def bench_obstacles(
    size: float = 100.0, density: float = BENCH_DENSITY, seed: int = BENCH_OBSTACLE_SEED
) -> tuple:
    """The benchmark's obstacle field as scenario items (``ObstacleSpec``): boxes and
    cylinders covering ``density`` of the [0, size]² m region (§6.5.1.2), 1–5 m wide."""
    cfg = ObstaclesConfig()
    prims = generate_obstacles(
        (0.0, 0.0, size, size),
        density,
        np.random.default_rng(seed),
        cfg.min_size,
        cfg.max_size,
        cfg.height,
    )
    return tuple(
        ObstacleSpec(
            shape=p.kind,
            position=p.center,
            size=(2 * p.half_size[0], 2 * p.half_size[1]),
            height=p.height,
            yaw=math.degrees(p.yaw),
        )
        for p in prims
    )


def fixed_density_size(robots: int) -> float:
    """Side (m) of the square region that holds ``robots`` robots at BENCH_ROBOTS_PER_M2."""
    return math.sqrt(robots / BENCH_ROBOTS_PER_M2)


def bench_scenario(
    robots: int,
    seconds: float,
    dynamics: str = "mujoco",
    controller: str = BENCH_CONTROLLER,
    size: float | None = None,
):
    """The benchmark world: the default scenario (Table 11 tasks, allocation, communication) in
    the thesis 100 × 100 m region (or ``size`` × ``size`` m) with walls and the fixed 10.5 %
    obstacle field generated for it, ``robots`` robots at random obstacle-free starts,
    ``seconds`` s long, every robot running ``controller``."""
    sc = default_scenario(
        [
            f"swarm.count={robots}",
            "swarm.start='random'",
            f"run.duration={seconds}",
            f"run.dynamics='{dynamics}'",
            "run.seed=1",
            f"controller.name='{_REGISTERED[controller]}'",
            *([f"world.size={size!r}"] if size is not None else []),
        ]
    )
    items = bench_obstacles(sc.world.size)
    obstacles = dataclasses.replace(sc.world.obstacles, density=0.0, items=items)
    return dataclasses.replace(sc, world=dataclasses.replace(sc.world, obstacles=obstacles))


def _raw_times(sim, seconds: float) -> tuple[float, float]:
    """Wall and CPU time (s) of the backend alone for ``seconds`` s from the sim's initial
    state, on a copy of its model, every wheel at half its top speed."""
    m = copy.copy(sim.model)
    wheel = 0.5 * sim.drive.max_wheel_speed
    if sim.scenario.run.dynamics == "kinematic":
        from mjswarm.kinematic import KinematicBackend  # lazy: mujoco (see the imports)

        backend = KinematicBackend(sim.world, m)
        backend.set_wheels(np.full((sim.n, 2), wheel))
        ticks = int(round(seconds * sim.scenario.run.control_hz))
        t0, c0 = time.perf_counter(), time.process_time()
        for _ in range(ticks):
            backend.advance(sim.substeps)
        return time.perf_counter() - t0, time.process_time() - c0
    import mujoco

    d = mujoco.MjData(m)
    d.qpos[:] = sim.data.qpos
    d.ctrl[sim.backend.act] = wheel
    steps = int(round(seconds / m.opt.timestep))
    t0, c0 = time.perf_counter(), time.process_time()
    for _ in range(steps):
        mujoco.mj_step(m, d)
    return time.perf_counter() - t0, time.process_time() - c0


class _ProcessClock:
    """Stands in for the ``time`` module inside ``mjswarm.sim`` during a case, so that the
    per-phase times it accumulates are this process's CPU time: on a shared machine, other
    processes' work then does not inflate them."""

    perf_counter = staticmethod(time.process_time)


def _phases_in_cpu_time() -> None:
    import mjswarm.sim  # lazy: mujoco (see the imports)

    mjswarm.sim.time = _ProcessClock


def _case(
    robots: int,
    seconds: float,
    dynamics: str,
    controller: str = BENCH_CONTROLLER,
    profile: str | None = None,
    fixed_density: bool = False,
) -> dict[str, Any]:
    from mjswarm.sim import Simulation  # lazy: mujoco (see the imports)

    load0 = os.getloadavg()[0]
    t0 = time.perf_counter()
    size = fixed_density_size(robots) if fixed_density else None
    scenario = bench_scenario(robots, seconds, dynamics, controller, size)
    sim = Simulation(scenario, trajectory_stride=10)
    build_s = time.perf_counter() - t0
    build_rss_kb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    raw_wall, raw_cpu = _raw_times(sim, seconds)
    _phases_in_cpu_time()
    t0, cpu0 = time.perf_counter(), time.process_time()
    if profile:
        import cProfile

        prof = cProfile.Profile()
        result = prof.runcall(sim.run)
        prof.dump_stats(profile)
    else:
        result = sim.run()
    full_wall, cpu = time.perf_counter() - t0, time.process_time() - cpu0
    ticks = max(sim.tick, 1)
    phase = {p: 1e6 * sim.phase_time[p] / (ticks * robots) for p in PHASES}
    rss_kb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    floor = mujoco_floor(profile, robots * result.sim_time, ticks * robots) if profile else {}
    return {
        **floor,
        "robots": robots,
        "dynamics": dynamics,
        "controller": controller,
        "status": result.status,
        "sim_seconds": result.sim_time,
        "robot_seconds_per_wall_second": robots * result.sim_time / full_wall,
        "robot_seconds_per_cpu_second": robots * result.sim_time / cpu if cpu > 0 else None,
        "raw_robot_seconds_per_wall_second": robots * seconds / raw_wall,
        "raw_robot_seconds_per_cpu_second": robots * seconds / raw_cpu if raw_cpu > 0 else None,
        "raw_loop": "kinematic_advance" if dynamics == "kinematic" else "mj_step",
        "overhead_ratio": full_wall / raw_wall,
        "overhead_ratio_cpu": cpu / raw_cpu if raw_cpu > 0 else None,
        "real_time_factor": result.sim_time / full_wall,
        "sense_us_per_robot_tick": phase["detect"],
        **{f"{p}_us_per_robot_tick": phase[p] for p in PHASES if p != "detect"},
        "wall_s_per_tick": full_wall / ticks,
        "cpu_s_per_tick": cpu / ticks,
        "build_s": build_s,
        "world_s": sim.setup_time["world"],
        "compile_s": sim.setup_time["compile"],
        "world_size_m": scenario.world.size,
        "build_peak_rss_mb": build_rss_kb / 1024.0,
        "collisions": int(np.sum(sim.backend.collisions)),
        "peak_rss_mb": rss_kb / 1024.0,
        "load_average": [load0, os.getloadavg()[0]],  # 1-min load at start and end (others' work)
    }


def mujoco_call_seconds(profile: str) -> dict[str, float]:
    """Seconds spent inside each MuJoCo C function (``mj_step``, ``mj_kinematics``
    …) in the cProfile dump at path ``profile``: their own time, nothing of Python's."""
    import pstats

    out: dict[str, float] = {}
    for (file, _line, name), (_cc, _nc, own, _cum, _callers) in pstats.Stats(profile).stats.items():
        if file == "~" and "mujoco._functions." in name:
            fn = name.split("mujoco._functions.", 1)[1].rstrip(">")
            out[fn] = out.get(fn, 0.0) + own
    return out


def mujoco_floor(profile: str, robot_seconds: float, robot_ticks: int) -> dict[str, Any]:
    """The MuJoCo calls of a profiled full loop (``profile``: its cProfile dump) as a bound:
    their µs per robot-tick, and the robot-seconds per second the loop could reach if every
    line of Python above them cost nothing (``robot_seconds`` simulated over ``robot_ticks``
    robot-ticks). The profiler adds ~0.1 µs to each call, so the bound is a little low."""
    calls = mujoco_call_seconds(profile)
    total = sum(calls.values())
    return {
        "mujoco_calls_us_per_robot_tick": {
            k: 1e6 * v / robot_ticks for k, v in sorted(calls.items(), key=lambda kv: -kv[1])
        },
        "mujoco_only_robot_seconds_per_second": robot_seconds / total if total > 0 else None,
    }


def scaling_exponents(cases: Sequence[dict[str, Any]]) -> dict[str, float]:
    """Per dynamics, the slope of log(CPU time per tick) against log(robots), fitted over the
    cases with more than one robot (1 = linear); CPU time, so that other processes on the
    machine do not bend it."""
    out = {}
    for dyn in dict.fromkeys(c["dynamics"] for c in cases):
        good = [
            c for c in cases if c["dynamics"] == dyn and c["robots"] > 1 and c["status"] == "ok"
        ]
        if len({c["robots"] for c in good}) >= 2:
            x = np.log([c["robots"] for c in good])
            y = np.log([c.get("cpu_s_per_tick") or c["wall_s_per_tick"] for c in good])
            out[dyn] = float(np.polyfit(x, y, 1)[0])
    return out


def run_bench(
    robot_counts: Sequence[int] = DEFAULT_ROBOTS,
    seconds: float = 10.0,
    dynamics: Sequence[str] = ("mujoco",),
    profile_dir: str | None = None,
    controller: str = BENCH_CONTROLLER,
    fixed_density: bool = False,
) -> dict[str, Any]:
    """Run every case in its own single-threaded process; returns
    ``{"machine": ..., "cases": [...], "scaling_exponent": {dynamics: slope}}``. With
    ``profile_dir``, each case's full loop is profiled to ``{dir}/{dynamics}-{robots}.prof``;
    with ``fixed_density``, each case's region grows with its swarm (``fixed_density_size``)."""
    for var in _ONE_THREAD:
        os.environ.setdefault(var, "1")
    ctx = mp.get_context("spawn")
    cases = []
    for dyn in dynamics:
        for n in robot_counts:
            prof = os.path.join(profile_dir, f"{dyn}-{n}.prof") if profile_dir else None
            with ctx.Pool(1) as pool:
                cases.append(pool.apply(_case, (n, seconds, dyn, controller, prof, fixed_density)))
    import mujoco

    return {
        "machine": {
            "cpu_count": os.cpu_count(),
            "platform": platform.platform(),
            "python": platform.python_version(),
            "mujoco": mujoco.__version__,
            "date": time.strftime("%Y-%m-%d"),
        },
        "seconds": seconds,
        "cases": cases,
        "scaling_exponent": scaling_exponents(cases),
    }


def format_table(report: dict[str, Any]) -> str:
    """A plain-text table of a bench report (rates in robot-seconds per second, costs in µs per
    robot per tick, wall-clock phases)."""
    head = (
        f"{'robots':>6} {'dyn':>9} {'r-s/wall-s':>10} {'r-s/cpu-s':>9} {'raw/cpu-s':>9} "
        f"{'full/raw':>8} {'sense':>7} {'decide':>7} {'move':>7} {'RT x':>6} {'RSS MB':>6} "
        f"{'world s':>7} {'comp. s':>7}"
    )
    rows = [head]
    for c in report["cases"]:
        rows.append(
            f"{c['robots']:>6} {c['dynamics']:>9} {c['robot_seconds_per_wall_second']:>10.0f} "
            f"{c['robot_seconds_per_cpu_second'] or 0:>9.0f} "
            f"{c['raw_robot_seconds_per_cpu_second'] or 0:>9.0f} {c['overhead_ratio_cpu'] or 0:>8.2f} "
            f"{c['sense_us_per_robot_tick']:>7.1f} {c['decide_us_per_robot_tick']:>7.1f} "
            f"{c['move_us_per_robot_tick']:>7.1f} {c['real_time_factor']:>6.2f} {c['peak_rss_mb']:>6.0f} "
            f"{c['world_s']:>7.1f} {c['compile_s']:>7.1f}"
        )
        if c.get("mujoco_only_robot_seconds_per_second"):
            calls = c["mujoco_calls_us_per_robot_tick"]
            top = ", ".join(f"{k} {v:.1f}" for k, v in list(calls.items())[:4])
            rows.append(
                f"{'':>6} MuJoCo calls {sum(calls.values()):.1f} µs per robot-tick ({top}):"
                f" at most {c['mujoco_only_robot_seconds_per_second']:.0f} r-s/s if Python cost"
                " nothing"
            )
    for dyn, k in report.get("scaling_exponent", {}).items():
        rows.append(f"scaling exponent ({dyn}, CPU time per tick vs robots): {k:.2f}")
    return "\n".join(rows)


def add_arguments(p: argparse.ArgumentParser) -> None:
    """The ``bench`` command's options."""
    p.add_argument(
        "--robots", type=int, nargs="+", default=list(DEFAULT_ROBOTS), help="robot counts"
    )
    p.add_argument("--seconds", type=float, default=10.0, help="simulated seconds per case")
    p.add_argument(
        "--dynamics",
        nargs="+",
        choices=DEFAULT_DYNAMICS,
        default=list(DEFAULT_DYNAMICS),
        help="dynamics backends to measure",
    )
    p.add_argument(
        "--controller",
        choices=CONTROLLERS,
        default=BENCH_CONTROLLER,
        help="controller every robot runs (default: %(default)s)",
    )
    p.add_argument(
        "--sweep",
        type=int,
        metavar="RUNS",
        help="instead of the robot cases, time a sweep of about RUNS runs on 1 worker and on "
        "--sweep-workers workers (mjswarm/sweep_bench.py)",
    )
    p.add_argument(
        "--sweep-seconds", type=float, default=60.0, help="simulated seconds per sweep run"
    )
    p.add_argument("--sweep-workers", type=int, default=2, help="workers of the parallel sweep")
    p.add_argument(
        "--fixed-density",
        action="store_true",
        help=f"grow each case's region with its swarm: {BENCH_ROBOTS_PER_M2:g} robots per m² "
        "(1,000 robots in 100 × 100 m), the 10.5 %% obstacle field generated for that size",
    )
    p.add_argument("--json", action="store_true", help="print JSON instead of a table")
    p.add_argument(
        "--profile-dir",
        metavar="DIR",
        help="write a cProfile of each case's full loop to DIR, and report the time spent in "
        "MuJoCo's C functions (the rate no Python above them can beat)",
    )


def main(args: argparse.Namespace) -> int:
    """Run the suite for parsed ``args`` and print the report; returns the exit status."""
    if args.sweep is not None:
        if args.sweep < 1 or args.sweep_workers < 2 or not args.sweep_seconds > 0:
            print(
                "error: --sweep needs at least 1 run, --sweep-workers at least 2 and "
                "--sweep-seconds > 0",
                file=sys.stderr,
            )
            return 2
        case = sweep_case(args.sweep, args.sweep_seconds, args.sweep_workers)
        print(json.dumps({"sweep": case}, indent=2) if args.json else format_sweep(case))
        return 0
    if args.profile_dir:
        os.makedirs(args.profile_dir, exist_ok=True)
    report = run_bench(
        args.robots,
        args.seconds,
        args.dynamics,
        args.profile_dir,
        args.controller,
        args.fixed_density,
    )
    print(json.dumps(report, indent=2) if args.json else format_table(report))
    return 0


if __name__ == "__main__":
    parser = argparse.ArgumentParser(
        prog="python -m mjswarm.bench", description=__doc__.splitlines()[0]
    )
    add_arguments(parser)
    sys.exit(main(parser.parse_args()))
