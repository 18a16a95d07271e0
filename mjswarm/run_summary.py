"""The run's summary (``summary.json``): per robot distance (m), energy (J), collisions, tasks,
messages, allocations, final pose and tipping; for the run its status, simulated and wall time
(s), terrain (hfield error, m), tasks (with those no robot can reach), fairness, comms and the
fault windows (s)."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

from mjswarm.robot import CHASSIS_RADIUS
from mjswarm.robot_limits import robot_slope_limits
from mjswarm.world.reachability import reachable_grid, reachable_points

if TYPE_CHECKING:
    from mjswarm.dynamics import RobotState
    from mjswarm.run_records import RunResult
    from mjswarm.sim import Simulation


def run_summary(sim: Simulation, result: RunResult) -> dict[str, Any]:
    """The summary.json content of the run of ``sim`` that ended with ``result``."""
    state = sim.backend.state()
    robots = []
    allocated, managed = sim.watch.counts()
    for i, spec in enumerate(sim.world.robots):
        x, y, z = (float(v) for v in state.position[i])
        robots.append(
            {
                "id": spec.robot_id,
                "primary_type": spec.primary_type,
                "comm_unit": spec.comm_unit,
                "distance_m": float(sim.distance[i]),
                "energy_j": float(sim.backend.energy[i]),
                "collisions": int(sim.backend.collisions[i]),
                "tasks_completed": int(sim.tasks.completed[i])
                if len(sim.tasks.completed) > i
                else 0,
                "messages_sent": int(sim.medium.messages_sent[i])
                if len(sim.medium.messages_sent) > i
                else 0,
                "bytes_sent": int(sim.medium.bytes_sent[i])
                if len(sim.medium.bytes_sent) > i
                else 0,
                "tasks_allocated": int(allocated[i]),
                "tasks_managed": int(managed[i]),
                "excluded_intervals": sim.watch.intervals(i, sim.time),
                "allocation_times": sim.watch.allocations[i],
                "allocations_in_fault_window": sim.faults.allocations_by_window(
                    i, sim.watch.allocations[i], sim.time
                ),
                "final_pose": [x, y, z, float(state.yaw[i])],
                "tipped_s": None
                if np.isnan(sim.tipping.first_tipped[i])
                else float(sim.tipping.first_tipped[i]),
                "final_up_z": float(state.up_z[i]),
            }
        )
    return {
        "scenario": sim.scenario.name,
        "status": result.status,
        "reason": result.reason,
        "sim_time_s": float(result.sim_time),
        "wall_time_s": float(result.wall_time),
        "real_time_factor": float(result.sim_time / result.wall_time)
        if result.wall_time > 0
        else None,
        "dynamics": sim.scenario.run.dynamics,
        "seed": sim.scenario.run.seed,
        "control_hz": sim.scenario.run.control_hz,
        "physics_dt": sim.scenario.run.physics_dt,
        "robots": robots,
        "tipped": sim.tipping.ever(),
        "terrain": terrain_summary(sim),
        "tasks": {**sim.tasks.summary(), "unreachable": unreachable_tasks(sim, state)},
        "fairness": sim.tasks.summary().get("fairness"),
        "comms": sim.medium.summary(),
        "faults": sim.faults.windows(),
    }


def unreachable_tasks(sim: Simulation, state: RobotState) -> list[dict[str, Any]]:
    """The open task sources no upright robot can reach now: no ground within the task's
    arrival radius that is passable (no steeper than the robot climbs, off obstacles) and
    connected to a robot (``mjswarm.world.reachability``); their ids and positions (m)."""
    sources = sim.tasks.sources()
    if not sources:
        return []
    upright = ~sim.tipping.tipped & np.isfinite(state.position).all(axis=1)
    grid = reachable_grid(
        sim.world.terrain,
        robot_slope_limits().climb,
        list(sim.world.obstacles),
        state.position[upright, :2],
        CHASSIS_RADIUS,
    )
    where = np.array([s.position[:2] for s in sources], dtype=float)
    ok = reachable_points(sim.world.terrain, grid, where, sim.scenario.tasks.arrival_radius)
    return [
        {"task_id": int(s.task_id), "position": [float(v) for v in s.position]}
        for s, reach in zip(sources, ok.tolist(), strict=True)
        if not reach
    ]


def terrain_summary(sim: Simulation) -> dict[str, Any]:
    """The terrain's kind, hfield shape and, for a mesh, how far the hfield is from it
    (RMS and max height error at the cell centres, m)."""
    terrain = sim.world.terrain
    error = terrain.mesh_error
    return {
        "kind": sim.scenario.world.terrain.kind,
        "hfield_shape": list(terrain.heights.shape),
        "hfield_rms_error_m": None if error is None else error[0],
        "hfield_max_error_m": None if error is None else error[1],
    }
