"""The kinematic backend (thesis §5.1): commanded speed and heading, terrain following, overlap
as collision, motor degradation as a speed factor, and the same sensors as the MuJoCo backend."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from controllers.lowlevel import DiffDriveParams, twist_towards, wheels_from_twist
from mjswarm.kinematic import SKIN, KinematicBackend, standing_frames, twist_from_wheels
from mjswarm.robot import CHASSIS_HALF_EXTENTS, WHEEL_RADIUS
from mjswarm.scenario import default_scenario
from mjswarm.sim import Simulation
from mjswarm.types import ControlOutput, WheelCommand
from mjswarm.world.terrain import Terrain
from tests.helpers import ConstantWheels, one_robot, speeds

KINEMATIC = ["run.dynamics='kinematic'"]


class HeadingSpeed:
    """Tracks a fixed heading (rad) and speed (m/s) through the low-level controller."""

    def __init__(self, heading, speed, drive):
        self.direction = np.array([math.cos(heading), math.sin(heading), 0.0])
        self.speed, self.drive = speed, drive

    def step(self, perception, inbox=()):
        v, omega = twist_towards(self.direction, self.speed, perception, self.drive)
        return ControlOutput(wheels_from_twist(v, omega, self.drive))


def _sim(overrides, factory, terrain=None):
    """A kinematic simulation; ``factory(i, scenario, drive, rng)`` makes robot i's controller."""
    return Simulation(
        default_scenario(KINEMATIC + list(overrides)), controller_factory=factory, terrain=terrain
    )


def _constant(left, right):
    return lambda i, s, d, r: ConstantWheels(left, right)


def test_twist_from_wheels_inverts_wheels_from_twist():
    drive = DiffDriveParams()
    for v, omega in [(1.0, 0.0), (0.5, -1.2), (0.0, 2.0), (-0.7, 0.3)]:
        cmd = wheels_from_twist(v, omega, drive)
        got_v, got_w = twist_from_wheels(np.array([[cmd.left, cmd.right]]))
        assert got_v[0] == pytest.approx(v, abs=1e-12)
        assert got_w[0] == pytest.approx(omega, abs=1e-12)


def test_standing_frames_put_chassis_z_on_the_normal_and_heading_at_the_yaw():
    rng = np.random.default_rng(3)
    normal = rng.normal(size=(200, 3))
    normal[:, 2] = np.abs(normal[:, 2]) + 0.5
    normal /= np.linalg.norm(normal, axis=1, keepdims=True)
    yaw = rng.uniform(-math.pi, math.pi, 200)
    quat, heading, lateral = standing_frames(normal, yaw)
    mat = np.zeros((200, 9))
    for i in range(200):
        mujoco.mju_quat2Mat(mat[i], quat[i])
    mat = mat.reshape(-1, 3, 3)
    assert np.allclose(mat[:, :, 2], normal, atol=1e-12)
    assert np.allclose(mat[:, :, 0], heading, atol=1e-12)
    assert np.allclose(mat[:, :, 1], lateral, atol=1e-12)
    azimuth = np.arctan2(heading[:, 1], heading[:, 0])
    assert np.allclose(np.angle(np.exp(1j * (azimuth - yaw))), 0.0, atol=1e-12)


def test_kinematic_robot_drives_straight_at_commanded_speed():
    sim = one_robot(KINEMATIC, controller=ConstantWheels(20.0, 20.0))  # 20 rad/s x 0.1 m = 2 m/s
    assert isinstance(sim.backend, KinematicBackend)  # run.dynamics picks the backend
    sim.run(5.0)
    v, w = speeds(sim)
    assert np.allclose(v, 2.0, rtol=1e-9)  # from the first tick: no acceleration phase
    assert np.allclose(w, 0.0, atol=1e-12)
    _, poses = sim.trajectory_array()
    assert poses[-1, 0, :3] == pytest.approx([60.0, 50.0, WHEEL_RADIUS], abs=1e-9)


def test_kinematic_robot_turns_in_place_and_drives_arcs_exactly():
    spin = one_robot(KINEMATIC, controller=ConstantWheels(-5.0, 5.0))  # ω = r(ωR - ωL)/b = 2 rad/s
    spin.run(3.0)
    _, w = speeds(spin)
    assert np.allclose(w, 2.0, rtol=1e-9)
    _, poses = spin.trajectory_array()
    assert np.allclose(poses[:, 0, :2], 50.0, atol=1e-12)
    arc = one_robot(KINEMATIC, controller=ConstantWheels(10.0, 15.0))  # v = 1.25 m/s, ω = 1 rad/s
    arc.run(4.0)
    t, poses = arc.trajectory_array()
    radius = 1.25  # v/ω: a circle through (50, 50) centred at (50, 51.25)
    expect = np.column_stack([50 + radius * np.sin(t), 50 + radius * (1 - np.cos(t))])
    assert np.allclose(poses[:, 0, :2], expect, atol=1e-9)
    assert np.allclose(np.unwrap(poses[:, 0, 3]), t, atol=1e-9)


def test_kinematic_robot_tracks_commanded_heading_and_speed():
    scenario = default_scenario(
        KINEMATIC + ["swarm.count=1", "swarm.start_yaw=0.0", "world.obstacles.walls=false"]
    )
    sim = Simulation(
        scenario, controller_factory=lambda i, s, d, r: HeadingSpeed(math.pi / 2, 1.5, d)
    )
    sim.run(4.0)
    v, _ = speeds(sim)
    _, poses = sim.trajectory_array()
    assert abs(poses[-1, 0, 3] - math.pi / 2) < math.radians(0.5)
    assert np.mean(v[-10:]) == pytest.approx(1.5, rel=1e-3)


def _hill() -> Terrain:
    """One Gaussian hill, 5 m high (σ = 8 m, slopes up to ~21°), centred at (50, 50) m."""
    g = np.linspace(0.0, 100.0, 101)
    gx, gy = np.meshgrid(g, g)
    return Terrain(
        (0.0, 0.0, 100.0, 100.0), 5.0 * np.exp(-((gx - 50) ** 2 + (gy - 50) ** 2) / (2 * 8.0**2))
    )


def test_kinematic_robot_follows_terrain_surface_and_normal():
    terrain = _hill()
    sim = _sim(
        [
            "swarm.count=1",
            "swarm.start='fixed'",
            "swarm.positions=[[38.0, 46.0]]",
            "swarm.start_yaw=0.0",
            "world.obstacles.walls=false",
        ],
        _constant(15.0, 16.0),
        terrain=terrain,
    )
    data, body = sim.backend.data, sim.backend.body[0]
    path = 0.0
    last = sim.backend.state().position[0]
    for _ in range(100):
        sim.step()
        pos = data.xpos[body]
        normal = terrain.normal(pos[0], pos[1])
        ground = terrain.height(pos[0], pos[1])
        assert (pos[2] - ground) * normal[2] == pytest.approx(
            WHEEL_RADIUS, abs=1e-9
        )  # axle r from the plane
        assert np.allclose(
            data.xmat[body].reshape(3, 3)[:, 2], normal, atol=1e-9
        )  # chassis z on the normal
        path += float(np.linalg.norm(pos - last))
        last = pos.copy()
    slopes = terrain.slope(*np.asarray(sim.trajectory_array()[1][:, 0, :2]).T)
    assert np.max(slopes) > math.radians(5)  # the path really climbed hills
    v, _ = twist_from_wheels(np.array([[15.0, 16.0]]))
    assert path == pytest.approx(v[0] * 10.0, rel=0.02)  # commanded speed along the surface


def test_kinematic_robot_climbs_a_ramp_the_motors_could_not():
    xs = np.linspace(0, 100, 101)
    ramp = Terrain(
        (0.0, 0.0, 100.0, 100.0),
        np.tile(math.tan(math.radians(30)) * np.clip(xs - 25.0, 0, None), (101, 1)),
    )
    sim = _sim(
        [
            "swarm.count=1",
            "swarm.start='fixed'",
            "swarm.positions=[[20.0, 50.0]]",
            "swarm.start_yaw=0.0",
            "world.obstacles.walls=false",
        ],
        _constant(20.0, 20.0),
        terrain=ramp,
    )
    sim.run(10.0)
    v, _ = speeds(sim)
    assert v[-10:] == pytest.approx(
        2.0 * math.cos(math.radians(30)), rel=1e-6
    )  # plan speed of 2 m/s on 30°
    assert (
        sim.backend.state().position[0, 2] > 5.0
    )  # perfect kinematics: no slope limit but the behaviors'


def test_kinematic_robot_stops_at_wall_counts_one_collision_and_can_turn_away():
    sim = one_robot(
        KINEMATIC
        + ["world.obstacles.walls=true", "swarm.start='fixed'", "swarm.positions=[[96.0, 50.0]]"],
        controller=ConstantWheels(10.0, 10.0),
    )
    sim.run(6.0)
    state = sim.backend.state()
    front = state.position[0, 0] + CHASSIS_HALF_EXTENTS[0]
    assert SKIN - 1e-9 <= 100.0 - front < SKIN + 0.1  # stopped within one 0.1 m step of the skin
    assert sim.backend.collisions[0] == 1  # pushing for seconds is one event
    assert state.chassis_contact[0]
    sim.controllers[0] = ConstantWheels(-5.0, 5.0)  # turn in place, then drive away
    sim.run(1.6)
    sim.controllers[0] = ConstantWheels(10.0, 10.0)
    sim.run(2.0)
    assert sim.backend.state().position[0, 0] < 99.0
    assert not sim.backend.state().chassis_contact[0]


def test_kinematic_robots_driving_head_on_stop_without_overlapping():
    sim = _sim(
        [
            "swarm.count=2",
            "swarm.start='fixed'",
            "swarm.positions=[[45.0, 50.0], [55.0, 50.0]]",
            "world.obstacles.walls=false",
        ],
        lambda i, s, d, r: HeadingSpeed(0.0 if i == 0 else math.pi, 2.0, d),
    )
    sim.backend.place(np.array([[45.0, 50.0], [55.0, 50.0]]), np.array([0.0, math.pi]))
    sim.run(5.0)
    state = sim.backend.state()
    gap = abs(state.position[1, 0] - state.position[0, 0]) - 2 * CHASSIS_HALF_EXTENTS[0]
    assert SKIN - 1e-9 <= gap < SKIN + 2 * 0.25 + 1e-9
    assert list(sim.backend.collisions) == [1, 1]


def test_speed_scale_is_the_kinematic_motor_degradation():
    sim = one_robot(KINEMATIC, controller=ConstantWheels(20.0, 20.0))
    sim.backend.speed_scale[0] = 0.5
    sim.run(2.0)
    v, _ = speeds(sim)
    assert np.allclose(v, 1.0, rtol=1e-9)
    sim.backend.scale_motor(0, np.array([False, True]), 0.0)  # a dead right wheel: pivots about it
    sim.run(1.0)
    _, w = speeds(sim)
    assert w[-1] == pytest.approx(
        -WHEEL_RADIUS * 20.0 * 0.5 / 0.5, rel=1e-9
    )  # left wheel still at half
    sim.backend.scale_motor(0, np.array([True, True]), 1.0)
    sim.run(1.0)
    assert speeds(sim)[0][-1] == pytest.approx(2.0, rel=1e-9)


def test_kinematic_energy_matches_mujoco_motor_work_on_a_straight_run():
    kin = one_robot(KINEMATIC, controller=ConstantWheels(20.0, 20.0))
    kin.run(6.0)
    dyn = one_robot(controller=ConstantWheels(20.0, 20.0))
    dyn.run(6.0)
    assert kin.backend.energy[0] == pytest.approx(dyn.backend.energy[0], rel=0.05)


def test_kinematic_non_finite_command_stops_the_run_as_unstable():
    class NaNAfterOne:
        def step(self, perception, inbox=()):
            return ControlOutput(WheelCommand(float("nan") if perception.time >= 1.0 else 1.0, 1.0))

    result = one_robot(KINEMATIC, controller=NaNAfterOne()).run(3.0)
    assert result.status == "unstable"
    assert "non-finite" in result.reason
    assert 0.9 < result.sim_time < 1.2


_SENSED = [
    "swarm.count=3",
    "swarm.start='fixed'",
    "swarm.positions=[[40.0, 40.0], [43.0, 41.0], [38.0, 44.0]]",
    "world.obstacles.walls=false",
    "sensors.noise=0.0",
    "world.obstacles.items=[{shape='box', position=[42.0, 37.5], size=[4.0, 2.0]},"
    " {shape='cylinder', position=[36.0, 40.0], size=[2.0, 2.0]}]",
]


def _assert_same_readings(a, b, tol):
    """Perceptions a and b (lists) report the same robots and steep points, and obstacle hit
    points within ``tol`` m (one grazing ray may differ when tol > 0); returns the hit count."""
    hits = 0
    for pa, pb in zip(a, b, strict=True):
        assert pa.robots.ids.tolist() == pb.robots.ids.tolist()
        assert np.array_equal(pa.steep_points, pb.steep_points)
        if tol == 0.0:
            assert np.array_equal(pa.obstacle_points, pb.obstacle_points)
        elif len(pa.obstacle_points) and len(pb.obstacle_points):
            assert abs(len(pa.obstacle_points) - len(pb.obstacle_points)) <= 1
            gap = np.linalg.norm(
                pb.obstacle_points[:, None] - pa.obstacle_points[None], axis=2
            ).min(axis=1)
            assert np.sort(gap)[: max(1, len(gap) - 1)].max() < tol
        hits += len(pb.obstacle_points)
    return hits


def test_kinematic_sensor_readings_equal_mujoco_backend_at_identical_poses():
    """After kinematic moves on a hill, the MuJoCo backend's data with every robot's root put at
    the kinematic robot's mocap pose senses exactly the same: the kinematic data is what the
    rays see (bodies, static geoms)."""
    ground = _hill()
    kin = _sim(_SENSED, lambda i, s, d, r: ConstantWheels(4.0, 5.0), terrain=ground)
    kin.run(1.5)
    dyn = Simulation(
        default_scenario(_SENSED), controller_factory=_constant(0.0, 0.0), terrain=ground
    )
    pose = kin.backend.poses()
    dyn.data.qpos[dyn.backend.qpos_adr[:, None] + np.arange(7)] = pose
    mujoco.mj_forward(dyn.model, dyn.data)
    sk, sd = kin.backend.state(), dyn.backend.state()
    assert np.array_equal(sk.position, sd.position)
    hits = _assert_same_readings(dyn.detect(sd), kin.detect(sk), tol=0.0)
    assert hits > 10
    assert ground.slope(sk.position[:, 0], sk.position[:, 1]).min() > math.radians(
        5
    )  # really tilted


def test_kinematic_placement_matches_mujoco_rest_pose_and_readings_on_flat_ground():
    """Robots resting under MuJoCo physics, then placed kinematically at the same (x, y, yaw):
    same pose within 1 cm, same detections, obstacle hit points within 2 cm."""
    dyn = Simulation(default_scenario(_SENSED), controller_factory=_constant(0.0, 0.0))
    dyn.run(1.0)  # settle on the wheels and casters
    kin = _sim(_SENSED, _constant(0.0, 0.0))
    rest = dyn.backend.state()
    kin.backend.place(rest.position[:, :2], rest.yaw)
    placed = kin.backend.state()
    assert np.allclose(placed.position, rest.position, atol=0.01)
    assert np.allclose(placed.heading, rest.heading, atol=0.02)
    seen = kin.detect(placed)
    hits = _assert_same_readings(dyn.detect(rest), seen, tol=0.02)
    assert hits > 10
    assert sum(len(p.robots) for p in seen) >= 4  # two pairs within RSDSR see each other


def test_scenario_motor_degradation_fault_slows_a_kinematic_robot():
    """The fault schedule (mjswarm.faults) acts on the kinematic backend too: never a no-op."""
    sim = one_robot(
        KINEMATIC + ["faults=[{robot=0, kind='motor_degradation', magnitude=0.25, start=1.0}]"],
        controller=ConstantWheels(20.0, 20.0),
    )
    sim.run(3.0)
    v, _ = speeds(sim)
    assert np.allclose(v[:10], 2.0, rtol=1e-9)
    assert np.allclose(v[-10:], 0.5, rtol=1e-9)


def test_fast_kinematic_robot_at_a_slow_control_rate_cannot_jump_through_a_wall():
    """10 m/s at 1 Hz is a 10 m tick: it is split into moves short enough to meet the wall."""
    over = [
        "world.obstacles.walls=true",
        "swarm.start='fixed'",
        "swarm.positions=[[95.0, 50.0]]",
        "swarm.max_speed=10.0",
        "run.control_hz=1.0",
    ]
    sim = one_robot(KINEMATIC + over, controller=ConstantWheels(100.0, 100.0))
    sim.run(3.0)
    front = sim.backend.state().position[0, 0] + CHASSIS_HALF_EXTENTS[0]
    assert 100.0 - SKIN - 0.5 <= front <= 100.0 - SKIN + 1e-9
    assert sim.backend.collisions[0] == 1
