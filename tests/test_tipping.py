"""Tipping as physics: an inverted robot rests on its body and reports it; the tilt watch."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from mjswarm.robot_limits import robot_slope_limits
from mjswarm.scenario import ScenarioError, default_scenario
from mjswarm.sim import Simulation
from mjswarm.tipping import TipWatch
from mjswarm.world.terrain import Terrain
from tests.helpers import ConstantWheels, one_robot


def _turn_over(sim: Simulation, roll_deg: float, lift: float) -> None:
    """Put robot 0 at rest rolled by ``roll_deg`` about its heading, ``lift`` m above the axle
    height (MuJoCo backend)."""
    adr = sim.backend.qpos_adr[0]
    half = math.radians(roll_deg) / 2
    sim.data.qpos[adr + 2] += lift
    sim.data.qpos[adr + 3 : adr + 7] = (math.cos(half), math.sin(half), 0.0, 0.0)
    sim.data.qvel[sim.backend.qvel_adr[0] : sim.backend.qvel_adr[0] + 6] = 0.0
    mujoco.mj_forward(sim.model, sim.data)


def test_a_robot_dropped_upside_down_stays_there_cannot_drive_and_reports_tipped(tmp_path):
    sim = one_robot(controller=ConstantWheels(20.0, 20.0))
    _turn_over(sim, 180.0, 0.4)
    start = sim.backend.state().position[0].copy()
    result = sim.run(4.0)
    state = sim.backend.state()
    assert result.status == "ok"
    assert state.up_z[0] < -0.9  # still upside down, resting on its body and roll bar
    assert np.linalg.norm(state.position[0, :2] - start[:2]) < 0.3  # wheels spin in the air
    assert sim.backend.collisions[0] == 0  # resting on the ground is no collision
    robot = result.summary["robots"][0]
    assert result.summary["tipped"] == [0]
    assert robot["tipped_s"] == pytest.approx(0.1, abs=0.05)  # the first tick it was seen
    assert robot["final_up_z"] < -0.9
    assert sim.sensors.health.tipped[0]  # the tilt sensor tells the brain
    sim.save_outputs(tmp_path, result)
    traj = np.load(tmp_path / "trajectory.npz")
    q = traj["quat"][:, 0]
    up_z = 1 - 2 * (q[:, 1] ** 2 + q[:, 2] ** 2)
    assert traj["quat"].shape == (*traj["poses"].shape[:2], 4)
    assert up_z[-1] < -0.9


def test_an_upright_robot_on_flat_ground_never_touches_it_with_its_body():
    sim = one_robot(controller=ConstantWheels(15.0, 12.0))
    result = sim.run(5.0)
    assert result.summary["tipped"] == []
    assert result.summary["robots"][0]["tipped_s"] is None
    assert result.summary["robots"][0]["final_up_z"] == pytest.approx(1.0, abs=1e-3)
    chassis = sim.backend.chassis_geom[0]
    geoms = sim.data.contact.geom[: sim.data.ncon]
    assert not (geoms == chassis).any()  # wheels and casters carry it


def test_stop_on_tip_ends_the_run_with_status_tipped():
    sim = one_robot(["run.stop_on_tip=true"], controller=ConstantWheels(0.0, 0.0))
    _turn_over(sim, 120.0, 0.3)
    result = sim.run(5.0)
    assert result.status == "tipped"
    assert "robot 0" in result.reason
    assert result.sim_time < 2.0  # stopped at the tip, not at the end


def test_a_tipped_robot_neither_bids_nor_is_acknowledged():
    """§6.5.3.3: a physical fault takes the robot out of allocation (its allocator sees the
    tilt sensor in its perception)."""
    sim = one_robot(["swarm.count=2", "swarm.start='center'"])
    _turn_over(sim, 180.0, 0.4)
    sim.run(2.0)
    assert sim.sensors.health.tipped.tolist() == [True, False]
    assert not sim.team.planners[0].can_allocate
    assert sim.team.planners[1].can_allocate


def test_tip_watch_needs_the_tilt_to_last_and_clears_when_upright_again():
    tip = math.radians(60.0)
    w = TipWatch(2, tip, hold=1.0)
    down = np.array([-1.0, 1.0])
    assert w.update(0.1, down).tolist() == []  # a moment is not tipped
    w.update(0.5, np.array([1.0, 1.0]))  # a bounce back: the count starts again
    for t in np.arange(0.6, 1.55, 0.1):
        w.update(t, down)
    assert not w.tipped[0]
    assert w.update(1.6, down).tolist() == [0]  # past 60° for 1 s
    assert w.first_tipped[0] == pytest.approx(0.6)
    for t in np.arange(1.7, 3.0, 0.1):
        w.update(t, np.array([math.cos(tip) + 0.01, 1.0]))  # just inside the tip angle
    assert not w.tipped[0]
    assert w.ever() == [0]  # the first tip is remembered


def test_tip_angle_is_the_models_static_tip_over_angle():
    limits = robot_slope_limits()
    # CoM 0.143 m above the ground, wheels ±0.25 m from it: atan(0.25 / 0.143) = 60.3°
    assert limits.tip == pytest.approx(60.3, abs=0.2)
    assert limits.com_height == pytest.approx(0.1429, abs=1e-3)


def test_kinematic_backend_reports_a_robot_driven_onto_a_wall_steeper_than_its_tip_angle():
    """The kinematic model keeps robots on the surface: on a 70° face its chassis is tilted
    past the tip angle, so it reports tipped from its pose."""
    xs = np.linspace(0, 100, 401)
    row = np.tan(math.radians(70.0)) * np.clip(xs - 52.0, 0, None)
    wall = Terrain((0.0, 0.0, 100.0, 100.0), np.tile(np.minimum(row, 5.0), (401, 1)))
    scenario = default_scenario(
        [
            "swarm.count=1",
            "swarm.start='fixed'",
            "swarm.positions=[[50.0, 50.0]]",
            "swarm.start_yaw=0.0",
            "world.obstacles.walls=false",
            "world.terrain.resolution=0.25",
            "run.dynamics='kinematic'",
        ]
    )
    sim = Simulation(
        scenario, controller_factory=lambda i, s, d, r: ConstantWheels(12.0, 12.0), terrain=wall
    )
    result = sim.run(4.0)
    assert result.summary["tipped"] == [0]
    assert result.summary["robots"][0]["tipped_s"] > 0.5  # after reaching the face


def test_start_placer_refuses_a_slope_the_robot_cannot_stand_on():
    xs = np.linspace(0, 100, 101)
    ramp = Terrain((0.0, 0.0, 100.0, 100.0), np.tile(np.tan(math.radians(30.0)) * xs, (101, 1)))
    scenario = default_scenario(["swarm.count=2", "world.obstacles.walls=false"])
    with pytest.raises(ScenarioError, match=r"swarm\.start.*30\.0° slope.*at most 20\.5°"):
        Simulation(scenario, terrain=ramp)
    random = default_scenario(["swarm.count=2", "swarm.start='random'"])
    with pytest.raises(ScenarioError, match="steeper than the 20.5°"):
        Simulation(random, terrain=ramp)
