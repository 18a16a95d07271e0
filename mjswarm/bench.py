"""Benchmark: robot-seconds simulated per wall-second, full loop vs raw ``mj_step``.

Every case runs in a fresh process (so peak memory is the case's own). In that process the
same compiled model is stepped twice from the same initial state: once by the raw
``mj_step`` loop with constant wheel commands, once by the full simulation loop (sensing,
controllers, accounting, physics). Their ratio is the cost of everything above physics.
"""

from __future__ import annotations

import math
import multiprocessing as mp
import platform
import resource
import time
from collections.abc import Sequence
from typing import Any

import numpy as np

BENCH_DENSITY = 0.105  # thesis §6.5.1.2 obstacle density


def bench_scenario(robots: int, seconds: float, dynamics: str = "mujoco"):
    """The benchmark world: thesis 100 × 100 m region, 10.5 % obstacles, random starts."""
    from mjswarm.scenario import default_scenario

    return default_scenario([
        f"swarm.count={robots}", "swarm.start='random'", f"world.obstacles.density={BENCH_DENSITY}",
        f"run.duration={seconds}", f"run.dynamics='{dynamics}'", "run.seed=1",
    ])


def _wander_factory(robot_id, scenario, drive, rng):
    """Random waypoints across the region: keeps every robot driving (and bumping) all run."""
    from controllers.waypoint import WaypointController

    s = scenario.world.size
    pts = [tuple(p) for p in rng.uniform(5, s - 5, size=(20, 2))]
    return WaypointController(pts, drive, tolerance=1.0)


def _case(robots: int, seconds: float, dynamics: str) -> dict[str, Any]:
    import mujoco

    from mjswarm.sim import Simulation

    scenario = bench_scenario(robots, seconds, dynamics)
    sim = Simulation(scenario, controller_factory=_wander_factory, trajectory_stride=10)
    # raw loop on a copy of the same model and state
    m = sim.model
    d = mujoco.MjData(m)
    d.qpos[:] = sim.data.qpos
    d.ctrl[sim.backend.act] = 0.5 * sim.drive.max_wheel_speed
    steps = int(round(seconds / m.opt.timestep))
    t0 = time.perf_counter()
    for _ in range(steps):
        mujoco.mj_step(m, d)
    raw_wall = time.perf_counter() - t0
    result = sim.run()
    full_wall = result.wall_time
    ticks = max(sim.tick, 1)
    rss_kb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    return {
        "robots": robots,
        "dynamics": dynamics,
        "status": result.status,
        "sim_seconds": seconds,
        "robot_seconds_per_wall_second": robots * result.sim_time / full_wall,
        "raw_robot_seconds_per_wall_second": robots * seconds / raw_wall,
        "overhead_ratio": full_wall / raw_wall,
        "sense_us_per_robot_tick": 1e6 * sim.phase_time["detect"] / (ticks * robots),
        "decide_us_per_robot_tick": 1e6 * sim.phase_time["decide"] / (ticks * robots),
        "wall_s_per_tick": full_wall / ticks,
        "peak_rss_mb": rss_kb / 1024.0,
    }


def run_bench(robot_counts: Sequence[int], seconds: float, dynamics: Sequence[str] = ("mujoco",)) -> dict[str, Any]:
    """Run every case in its own process; returns ``{"machine": ..., "cases": [...]}``."""
    ctx = mp.get_context("spawn")
    cases = []
    for dyn in dynamics:
        for n in robot_counts:
            with ctx.Pool(1) as pool:
                cases.append(pool.apply(_case, (n, seconds, dyn)))
    report: dict[str, Any] = {
        "machine": {"cpu_count": mp.cpu_count(), "platform": platform.platform(),
                    "python": platform.python_version()},
        "cases": cases,
    }
    good = [c for c in cases if c["robots"] > 1]
    if len(good) >= 2:
        x = np.log([c["robots"] for c in good])
        y = np.log([c["wall_s_per_tick"] for c in good])
        report["scaling_exponent"] = float(np.polyfit(x, y, 1)[0])
    return report


def format_table(report: dict[str, Any]) -> str:
    """A plain-text table of a bench report."""
    head = f"{'robots':>6} {'dyn':>9} {'robot-s/s':>10} {'raw r-s/s':>10} {'full/raw':>8} {'sense us':>9} {'decide us':>9} {'RSS MB':>7}"
    rows = [head]
    for c in report["cases"]:
        rows.append(f"{c['robots']:>6} {c['dynamics']:>9} {c['robot_seconds_per_wall_second']:>10.0f} "
                    f"{c['raw_robot_seconds_per_wall_second']:>10.0f} {c['overhead_ratio']:>8.2f} "
                    f"{c['sense_us_per_robot_tick']:>9.1f} {c['decide_us_per_robot_tick']:>9.1f} {c['peak_rss_mb']:>7.0f}")
    if "scaling_exponent" in report:
        rows.append(f"scaling exponent (wall time per tick vs robots): {report['scaling_exponent']:.2f}")
    if not math.isfinite(report.get("scaling_exponent", 0.0)):
        rows.append("scaling exponent: n/a")
    return "\n".join(rows)
