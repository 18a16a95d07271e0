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
single-threaded process); ``robot_seconds_per_cpu_second`` is the same rate per CPU second.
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

BENCH_DENSITY = 0.105  # thesis §6.5.1.2 obstacle density
BENCH_OBSTACLE_SEED = 7
DEFAULT_ROBOTS = (5, 50, 200, 1000)
DEFAULT_DYNAMICS = ("mujoco", "kinematic")
# The controller every robot runs. "waypoint": random waypoints (below); switch to "behavior"
# (the scenario's real brain, controllers/brain.py) once it exists.
BENCH_CONTROLLER = "waypoint"
PHASES = ("detect", "decide", "deliver", "move", "account")
_ONE_THREAD = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")


@cache
def bench_obstacles(
    size: float = 100.0, density: float = BENCH_DENSITY, seed: int = BENCH_OBSTACLE_SEED
) -> tuple:
    """The benchmark's obstacle field as scenario items (``ObstacleSpec``): boxes and
    cylinders covering ``density`` of the [0, size]² m region (§6.5.1.2), 1–5 m wide."""
    from mjswarm.scenario import ObstaclesConfig, ObstacleSpec
    from mjswarm.world.obstacles import generate_obstacles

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


def bench_scenario(robots: int, seconds: float, dynamics: str = "mujoco"):
    """The benchmark world: thesis 100 × 100 m region, walls, the fixed 10.5 % obstacle field,
    ``robots`` robots at random obstacle-free starts, ``seconds`` s long."""
    from mjswarm.scenario import default_scenario

    sc = default_scenario(
        [
            f"swarm.count={robots}",
            "swarm.start='random'",
            f"run.duration={seconds}",
            f"run.dynamics='{dynamics}'",
            "run.seed=1",
            f"controller.name='{BENCH_CONTROLLER}'",
        ]
    )
    obstacles = dataclasses.replace(
        sc.world.obstacles, density=0.0, items=bench_obstacles(sc.world.size)
    )
    return dataclasses.replace(sc, world=dataclasses.replace(sc.world, obstacles=obstacles))


def _wander_factory(robot_id, scenario, drive, rng):
    """Random waypoints across the region: keeps every robot driving (and bumping) all run."""
    from controllers.waypoint import WaypointController

    s = scenario.world.size
    pts = [tuple(p) for p in rng.uniform(5, s - 5, size=(20, 2))]
    return WaypointController(pts, drive, tolerance=1.0)


def _raw_wall(sim, seconds: float) -> float:
    """Wall time (s) of the backend alone for ``seconds`` s from the sim's initial state, on a
    copy of its model, every wheel at half its top speed."""
    m = copy.copy(sim.model)
    wheel = 0.5 * sim.drive.max_wheel_speed
    if sim.scenario.run.dynamics == "kinematic":
        from mjswarm.kinematic import KinematicBackend

        backend = KinematicBackend(sim.world, m)
        backend.set_wheels(np.full((sim.n, 2), wheel))
        ticks = int(round(seconds * sim.scenario.run.control_hz))
        t0 = time.perf_counter()
        for _ in range(ticks):
            backend.advance(sim.substeps)
        return time.perf_counter() - t0
    import mujoco

    d = mujoco.MjData(m)
    d.qpos[:] = sim.data.qpos
    d.ctrl[sim.backend.act] = wheel
    steps = int(round(seconds / m.opt.timestep))
    t0 = time.perf_counter()
    for _ in range(steps):
        mujoco.mj_step(m, d)
    return time.perf_counter() - t0


def _case(robots: int, seconds: float, dynamics: str, profile: str | None = None) -> dict[str, Any]:
    from mjswarm.sim import Simulation

    t0 = time.perf_counter()
    scenario = bench_scenario(robots, seconds, dynamics)
    factory = _wander_factory if BENCH_CONTROLLER == "waypoint" else None
    sim = Simulation(scenario, controller_factory=factory, trajectory_stride=10)
    build_s = time.perf_counter() - t0
    raw_wall = _raw_wall(sim, seconds)
    cpu0 = time.process_time()
    if profile:
        import cProfile

        prof = cProfile.Profile()
        result = prof.runcall(sim.run)
        prof.dump_stats(profile)
    else:
        result = sim.run()
    cpu = time.process_time() - cpu0
    full_wall = result.wall_time
    ticks = max(sim.tick, 1)
    per_robot_tick = {
        f"{p}_us_per_robot_tick": 1e6 * sim.phase_time[p] / (ticks * robots) for p in PHASES
    }
    rss_kb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    return {
        "robots": robots,
        "dynamics": dynamics,
        "controller": BENCH_CONTROLLER,
        "status": result.status,
        "sim_seconds": result.sim_time,
        "robot_seconds_per_wall_second": robots * result.sim_time / full_wall,
        "robot_seconds_per_cpu_second": robots * result.sim_time / cpu if cpu > 0 else None,
        "raw_robot_seconds_per_wall_second": robots * seconds / raw_wall,
        "raw_loop": "kinematic_advance" if dynamics == "kinematic" else "mj_step",
        "overhead_ratio": full_wall / raw_wall,
        "real_time_factor": result.sim_time / full_wall,
        "sense_us_per_robot_tick": per_robot_tick["detect_us_per_robot_tick"],
        **{k: v for k, v in per_robot_tick.items() if k != "detect_us_per_robot_tick"},
        "wall_s_per_tick": full_wall / ticks,
        "build_s": build_s,
        "collisions": int(np.sum(sim.backend.collisions)),
        "peak_rss_mb": rss_kb / 1024.0,
    }


def scaling_exponents(cases: Sequence[dict[str, Any]]) -> dict[str, float]:
    """Per dynamics, the slope of log(wall time per tick) against log(robots), fitted over the
    cases with more than one robot (1 = linear)."""
    out = {}
    for dyn in dict.fromkeys(c["dynamics"] for c in cases):
        good = [
            c for c in cases if c["dynamics"] == dyn and c["robots"] > 1 and c["status"] == "ok"
        ]
        if len({c["robots"] for c in good}) >= 2:
            x = np.log([c["robots"] for c in good])
            y = np.log([c["wall_s_per_tick"] for c in good])
            out[dyn] = float(np.polyfit(x, y, 1)[0])
    return out


def run_bench(
    robot_counts: Sequence[int] = DEFAULT_ROBOTS,
    seconds: float = 10.0,
    dynamics: Sequence[str] = ("mujoco",),
    profile_dir: str | None = None,
) -> dict[str, Any]:
    """Run every case in its own single-threaded process; returns
    ``{"machine": ..., "cases": [...], "scaling_exponent": {dynamics: slope}}``. With
    ``profile_dir``, each case's full loop is profiled to ``{dir}/{dynamics}-{robots}.prof``."""
    for var in _ONE_THREAD:
        os.environ.setdefault(var, "1")
    ctx = mp.get_context("spawn")
    cases = []
    for dyn in dynamics:
        for n in robot_counts:
            prof = os.path.join(profile_dir, f"{dyn}-{n}.prof") if profile_dir else None
            with ctx.Pool(1) as pool:
                cases.append(pool.apply(_case, (n, seconds, dyn, prof)))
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
    """A plain-text table of a bench report."""
    head = (
        f"{'robots':>6} {'dyn':>9} {'robot-s/s':>10} {'raw r-s/s':>10} {'full/raw':>8} "
        f"{'sense us':>9} {'decide us':>9} {'move us':>8} {'RT x':>6} {'RSS MB':>7}"
    )
    rows = [head]
    for c in report["cases"]:
        rows.append(
            f"{c['robots']:>6} {c['dynamics']:>9} {c['robot_seconds_per_wall_second']:>10.0f} "
            f"{c['raw_robot_seconds_per_wall_second']:>10.0f} {c['overhead_ratio']:>8.2f} "
            f"{c['sense_us_per_robot_tick']:>9.1f} {c['decide_us_per_robot_tick']:>9.1f} "
            f"{c['move_us_per_robot_tick']:>8.1f} {c['real_time_factor']:>6.2f} {c['peak_rss_mb']:>7.0f}"
        )
    for dyn, k in report.get("scaling_exponent", {}).items():
        rows.append(f"scaling exponent ({dyn}, wall time per tick vs robots): {k:.2f}")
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
    p.add_argument("--json", action="store_true", help="print JSON instead of a table")
    p.add_argument(
        "--profile-dir", metavar="DIR", help="write a cProfile of each case's full loop to DIR"
    )


def main(args: argparse.Namespace) -> int:
    """Run the suite for parsed ``args`` and print the report; returns the exit status."""
    if args.profile_dir:
        os.makedirs(args.profile_dir, exist_ok=True)
    report = run_bench(args.robots, args.seconds, args.dynamics, args.profile_dir)
    print(json.dumps(report, indent=2) if args.json else format_table(report))
    return 0


if __name__ == "__main__":
    parser = argparse.ArgumentParser(
        prog="python -m mjswarm.bench", description=__doc__.splitlines()[0]
    )
    add_arguments(parser)
    sys.exit(main(parser.parse_args()))
