"""Physics of the core: robots drive, turn, rest on terrain, collide, and runs are reproducible."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from controllers.lowlevel import twist_towards, wheels_from_twist
from mjswarm.paths import MODELS, ROBOT_XML
from mjswarm.scenario import default_scenario
from mjswarm.seeding import SeedStreams
from mjswarm.sim import Simulation
from mjswarm.types import ControlOutput, WheelCommand
from mjswarm.world.arena import build_world
from tests.helpers import ConstantWheels, one_robot, speeds


def test_robot_model_compiles_alone():
    model = mujoco.MjModel.from_xml_path(str(ROBOT_XML))
    assert model.nu == 2
    assert model.body("chassis").id > 0


@pytest.mark.parametrize(
    "overrides",
    [
        [],
        ["world.obstacles.density=0.105", "swarm.count=20", "swarm.start='random'"],
        ["world.terrain.kind='hills'", "world.terrain.height=3.0"],
        [
            "world.terrain.kind='mesh'",
            f"world.terrain.mesh='{MODELS / 'terrains' / 'depression.obj'}'",
        ],
        [
            "world.obstacles.items=[{shape='strongly_concave', position=[70.0, 50.0], size=[8.0, 8.0]}]"
        ],
    ],
)
def test_every_world_compiles(overrides):
    scenario = default_scenario(overrides)
    world = build_world(scenario, SeedStreams(0))
    model = world.compile()
    assert model.nu == 2 * scenario.swarm.count
    assert model.nhfield == (
        0 if scenario.world.terrain.kind == "flat" else 1
    )  # flat ground is a plane


def test_robot_drives_straight_at_commanded_speed():
    sim = one_robot(controller=ConstantWheels(20.0, 20.0))  # 20 rad/s x 0.1 m = 2.0 m/s
    sim.run(6.0)
    v, w = speeds(sim)
    steady = v[20:]  # after 2 s of acceleration
    assert np.mean(steady) == pytest.approx(2.0, rel=0.03)
    assert np.std(steady) < 0.05
    t, poses = sim.trajectory_array()
    assert abs(poses[-1, 0, 1] - 50.0) < 0.3  # no drift sideways
    assert abs(poses[-1, 0, 3]) < math.radians(2)


def test_robot_turns_in_place_at_commanded_rate():
    sim = one_robot(controller=ConstantWheels(-5.0, 5.0))  # ω = r(ωR - ωL)/b = 2 rad/s
    sim.run(4.0)
    v, w = speeds(sim)
    assert np.mean(w[10:]) == pytest.approx(2.0, rel=0.05)
    t, poses = sim.trajectory_array()
    assert np.linalg.norm(poses[-1, 0, :2] - [50, 50]) < 0.2  # turned on the spot


class HeadingSpeed:
    """Tracks a fixed heading (rad) and speed (m/s) through the low-level controller."""

    def __init__(self, heading, speed, drive):
        self.direction = np.array([math.cos(heading), math.sin(heading), 0.0])
        self.speed, self.drive = speed, drive

    def step(self, perception, inbox=()):
        v, omega = twist_towards(self.direction, self.speed, perception, self.drive)
        return ControlOutput(wheels_from_twist(v, omega, self.drive))


def test_lowlevel_tracks_commanded_heading_and_speed():
    """Tolerance: within 3 degrees and 5 % of speed, 3 s after a 90-degree heading change."""
    scenario = default_scenario(
        ["swarm.count=1", "swarm.start_yaw=0.0", "world.obstacles.walls=false"]
    )
    sim = Simulation(
        scenario, controller_factory=lambda i, s, d, r: HeadingSpeed(math.pi / 2, 1.5, d)
    )
    sim.run(6.0)
    v, w = speeds(sim)
    t, poses = sim.trajectory_array()
    assert abs(poses[-1, 0, 3] - math.pi / 2) < math.radians(3)
    assert np.mean(v[30:]) == pytest.approx(1.5, rel=0.05)


def _ramp_sim(slope_deg: float) -> Simulation:
    """A robot at x = 20 m facing a ramp of ``slope_deg`` that starts at x = 25 m."""
    from mjswarm.world.terrain import Terrain

    scenario = default_scenario(
        [
            "swarm.count=1",
            "swarm.start='fixed'",
            "swarm.positions=[[20.0, 50.0]]",
            "swarm.start_yaw=0.0",
            "world.obstacles.walls=false",
        ]
    )
    xs = np.linspace(0, 100, 101)
    row = np.tan(math.radians(slope_deg)) * np.clip(xs - 25.0, 0, None)
    ramp = Terrain((0.0, 0.0, 100.0, 100.0), np.tile(row, (101, 1)))
    return Simulation(
        scenario, controller_factory=lambda i, s, d, r: ConstantWheels(20.0, 20.0), terrain=ramp
    )


def test_robot_climbs_gentle_slope_but_not_one_steeper_than_its_motors_allow():
    # Motor torque limit 3 N·m per wheel at r = 0.1 m: 60 N drive vs 17.5 kg → climbs up to ~20°.
    gentle = _ramp_sim(8.0)
    gentle.run(15.0)
    steep = _ramp_sim(30.0)
    steep.run(15.0)
    vg, _ = speeds(gentle)
    vs, _ = speeds(steep)
    _, pg = gentle.trajectory_array()
    _, ps = steep.trajectory_array()
    assert pg[-1, 0, 0] > 45.0  # kept going up the 8° ramp
    assert np.mean(vg[-30:]) > 1.5
    assert ps[:, 0, 0].max() < 30.0  # stalled or slid back on the 30° ramp
    assert ps[-1, 0, 2] < 2.5  # never got more than ~4 m up it


def test_robots_rest_on_mesh_depression_surface_not_its_convex_hull():
    mesh = MODELS / "terrains" / "depression.obj"
    scenario = default_scenario(
        [
            "swarm.count=2",
            "swarm.start='fixed'",
            "swarm.positions=[[50.0, 50.0], [56.0, 50.0]]",
            "world.terrain.kind='mesh'",
            f"world.terrain.mesh='{mesh}'",
            "world.obstacles.walls=false",
            "world.terrain.resolution=0.5",
        ]
    )
    sim = Simulation(scenario, controller_factory=lambda i, s, d, r: ConstantWheels(0.0, 0.0))
    sim.run(3.0)
    state = sim.backend.state()
    ground = sim.world.terrain.height(state.position[:, 0], state.position[:, 1])
    assert ground[0] < -1.5  # the bowl floor, far below the hull's top at z = 0
    assert np.allclose(
        state.position[:, 2] - ground, 0.1, atol=0.03
    )  # axle = wheel radius above the surface


def _random_world_run(seed: int, dynamics: str = "mujoco"):
    scenario = default_scenario(
        [
            f"run.dynamics='{dynamics}'",
            "swarm.count=6",
            "swarm.start='random'",
            "world.obstacles.density=0.105",
            f"run.seed={seed}",
            "run.duration=8",
        ]
    )

    def factory(i, s, d, r):
        from controllers.waypoint import WaypointController

        return WaypointController([tuple(p) for p in r.uniform(10, 90, size=(3, 2))], d)

    sim = Simulation(scenario, controller_factory=factory)
    sim.run()
    return sim.trajectory_array()[1], sim.backend.energy.copy()


@pytest.mark.parametrize("dynamics", ["mujoco", "kinematic"])
def test_same_seed_gives_identical_trajectories(dynamics):
    a, ea = _random_world_run(3, dynamics)
    b, eb = _random_world_run(3, dynamics)
    c, _ = _random_world_run(4, dynamics)
    assert np.array_equal(a, b)
    assert np.array_equal(ea, eb)
    assert not np.array_equal(a[0], c[0])  # another seed: other starts


def test_chassis_hitting_a_wall_counts_one_collision():
    sim = one_robot(
        ["world.obstacles.walls=true", "swarm.start='fixed'", "swarm.positions=[[96.0, 50.0]]"],
        controller=ConstantWheels(10.0, 10.0),
    )
    result = sim.run(6.0)
    assert result.status == "ok"
    assert sim.backend.collisions[0] == 1  # pushing against the wall is one event, not one per step
    assert sim.backend.energy[0] > 0


class NaNWheels:
    def step(self, perception, inbox=()):
        if perception.time >= 1.0:
            return ControlOutput(WheelCommand(float("nan"), 1.0))
        return ControlOutput(WheelCommand(1.0, 1.0))


def test_unstable_simulation_stops_with_reason_and_time():
    sim = one_robot(controller=NaNWheels())
    result = sim.run(5.0)
    assert result.status == "unstable"
    assert "BADCTRL" in result.reason or "non-finite" in result.reason
    assert 0.9 < result.sim_time < 1.5
    assert result.summary["status"] == "unstable"


def test_robot_placed_on_a_slope_starts_at_rest_on_its_wheels():
    from mjswarm.world.terrain import Terrain

    xs = np.linspace(0, 100, 101)
    ramp = Terrain((0.0, 0.0, 100.0, 100.0), np.tile(np.tan(math.radians(12.0)) * xs, (101, 1)))
    scenario = default_scenario(
        [
            "swarm.count=1",
            "swarm.start='fixed'",
            "swarm.positions=[[40.0, 50.0]]",
            "swarm.start_yaw=30.0",
            "world.obstacles.walls=false",
        ]
    )
    sim = Simulation(
        scenario, controller_factory=lambda i, s, d, r: ConstantWheels(0.0, 0.0), terrain=ramp
    )
    start = sim.backend.state()
    sim.run(2.0)
    end = sim.backend.state()
    # no drop and no slide: only the velocity servo's creep (kv = 5 N·m·s/rad holds the 1.8 N·m
    # per wheel of gravity on 12° at 0.36 rad/s of error, i.e. ~3.6 cm/s downhill)
    assert abs(end.position[0, 2] - start.position[0, 2]) < 0.05
    assert np.linalg.norm(end.velocity) < 0.06
    tilt = math.degrees(math.acos(float(sim.data.xmat[sim.backend.body[0]].reshape(3, 3)[2, 2])))
    assert tilt == pytest.approx(12.0, abs=0.5)  # chassis stands along the slope's normal


def test_built_world_keeps_its_mjcf_as_text_so_the_garbage_collector_has_little_to_scan():
    """The dm_control MJCF tree (~2,500 Python objects per robot) is written to XML and
    dropped at build time; a simulation then holds a few dozen tracked objects per robot."""
    import gc

    def tracked_objects(robots: int) -> int:
        gc.collect()
        before = len(gc.get_objects())
        sim = Simulation(default_scenario([f"swarm.count={robots}", "swarm.start='random'"]))
        gc.collect()
        alive = len(gc.get_objects()) - before
        assert sim.world.compile().nbody == sim.model.nbody  # the XML is the whole world
        return alive

    per_robot = (tracked_objects(40) - tracked_objects(20)) / 20
    assert per_robot < 300
