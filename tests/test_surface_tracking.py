"""Robots follow the real mesh surface on a steep crater and a seabed-like DEM; flips show."""

from __future__ import annotations

import math

import numpy as np
import trimesh

from mjswarm.paths import SCENARIOS
from mjswarm.robot_limits import robot_slope_limits
from mjswarm.scenario import default_scenario, load_scenario
from mjswarm.sim import Simulation
from mjswarm.world.surface_tracking import placed_triangles, tracking_errors
from tests.helpers import ConstantWheels

COS_TIP = math.cos(math.radians(robot_slope_limits().tip))


def _drive_out(scenario, seconds: float) -> tuple[Simulation, np.ndarray]:
    """Robots driving nearly straight (random headings) for ``seconds``; their tracking errors."""
    sim = Simulation(
        scenario, controller_factory=lambda i, s, d, r: ConstantWheels(20.0, 20.0 - 0.3 * i)
    )
    sim.run(seconds)
    _, poses = sim.trajectory_array()
    q = np.asarray(sim.orientation)
    up_z = 1 - 2 * (q[..., 1] ** 2 + q[..., 2] ** 2)
    return sim, tracking_errors(placed_triangles(sim.scenario), poses[..., :3], up_z, COS_TIP)


def test_wheels_follow_a_steep_crater_mesh_within_15_cm():
    scenario = load_scenario(
        SCENARIOS / "real_terrain.toml",
        [
            "world.terrain.z_scale=1.4",  # inner walls up to ~43°
            "run.physics_dt=0.02",
            "swarm.count=4",
            "swarm.start='fixed'",
            "swarm.positions=[[50.0, 50.0], [45.0, 50.0], [50.0, 45.0], [55.0, 52.0]]",
        ],
    )
    sim, err = _drive_out(scenario, 25.0)
    _, poses = sim.trajectory_array()
    slope = np.degrees(sim.world.terrain.slope(poses[..., 0], poses[..., 1]))
    assert slope.max() > 25.0  # they did drive up the walls
    assert err.size > 500
    assert np.percentile(np.abs(err), 99) < 0.15  # measured 0.03 m
    assert sim.terrain_summary()["hfield_rms_error_m"] < 0.02


def test_wheels_follow_a_seabed_like_mesh_within_15_cm(tmp_path):
    n = 30  # 1,682 triangles over 100 × 100 m, in its own (UTM-like) coordinates
    x, y = np.meshgrid(np.linspace(0, 100, n), np.linspace(0, 100, n))
    z = 0.6 * np.sin(x / 7) * np.cos(y / 9) + 0.3 * np.sin(x / 3.1 + y / 4.3)
    z = z - 3.0 * np.exp(-(((y - 60) / 6) ** 2)) - 40.0  # a trench, 40 m down
    v = np.column_stack([x.ravel() + 2000, y.ravel() + 3000, z.ravel()])
    k = np.arange(n - 1)
    c = (k[:, None] * n + k[None, :]).ravel()
    f = np.concatenate(
        [np.column_stack([c, c + 1, c + n + 1]), np.column_stack([c, c + n + 1, c + n])]
    )
    trimesh.Trimesh(v, f, process=False).export(tmp_path / "seabed.stl")
    scenario = default_scenario(
        [
            f"world.terrain.mesh='{tmp_path / 'seabed.stl'}'",
            "world.terrain.offset=[-2000.0, -3000.0, 40.0]",
            "world.terrain.resolution=0.5",
            "swarm.count=3",
            "swarm.start='fixed'",
            "swarm.positions=[[20.0, 20.0], [20.0, 80.0], [50.0, 40.0]]",
        ]
    )
    sim, err = _drive_out(scenario, 15.0)
    assert err.size > 400
    assert np.percentile(np.abs(err), 99) < 0.15  # measured 0.02 m
    assert sim.terrain_summary()["hfield_rms_error_m"] < 0.02


def test_robots_driving_off_a_steep_crater_rim_flip_and_say_so():
    """Relief × 2.5: inner walls up to ~55°. Robots on the rim drive straight in and tumble;
    every robot that ends on its side or upside down is reported tipped, and the flips are in
    the trajectory's orientations."""
    scenario = load_scenario(
        SCENARIOS / "real_terrain.toml",
        [
            "world.terrain.z_scale=2.5",
            "run.physics_dt=0.02",
            "swarm.count=3",
            "swarm.start='fixed'",
            "swarm.start_yaw=180.0",
            "swarm.positions=[[81.0, 50.0], [81.0, 46.0], [81.0, 54.0]]",
        ],
    )
    sim = Simulation(scenario, controller_factory=lambda i, s, d, r: ConstantWheels(25.0, 25.0))
    result = sim.run(10.0)
    robots = result.summary["robots"]
    down = [r["id"] for r in robots if r["final_up_z"] < COS_TIP]
    assert down  # measured: robot 0 ends upside down (up_z −0.91)
    assert set(down) <= set(result.summary["tipped"])
    assert result.summary["tipped"] == [r["id"] for r in robots if r["tipped_s"] is not None]
    q = np.asarray(sim.orientation)[:, down[0]]
    assert (1 - 2 * (q[:, 1] ** 2 + q[:, 2] ** 2)).min() < 0.0  # the flip, tick by tick
