"""The slope limit derived from the robot model, checked on MuJoCo ramps either side of it,
and the downhill speed hold of the low-level controller."""

from __future__ import annotations

import math

import numpy as np
import pytest

from controllers.lowlevel import DiffDriveParams, command_from_force
from mjswarm.robot_limits import robot_slope_limits, slope_limits_of, with_robot_limits
from mjswarm.scenario import default_scenario
from mjswarm.sim import Simulation
from mjswarm.types import ControlOutput
from mjswarm.world.terrain import Terrain
from tests.helpers import ConstantWheels


def _ramp(slope_deg: float, start_x: float = 10.0, flat_until: float = 12.0) -> Simulation:
    """One robot on level ground at x = ``start_x`` facing +x, a ramp of ``slope_deg`` from
    x = ``flat_until`` m (0.25 m cells), wheels at full speed forward."""
    scenario = default_scenario(
        [
            "swarm.count=1",
            "swarm.start='fixed'",
            f"swarm.positions=[[{start_x}, 20.0]]",
            "swarm.start_yaw=0.0",
            "world.size=40.0",
            "world.obstacles.walls=false",
        ]
    )
    xs = np.linspace(0, 40, 161)
    row = np.tan(math.radians(slope_deg)) * np.clip(xs - flat_until, 0, None)
    ramp = Terrain((0.0, 0.0, 40.0, 40.0), np.tile(row, (161, 1)))
    return Simulation(
        scenario, controller_factory=lambda i, s, d, r: ConstantWheels(25.0, 25.0), terrain=ramp
    )


def test_slope_limit_of_the_model_is_its_drive_limit():
    lim = robot_slope_limits()
    # 2 × 3 N·m at r = 0.1 m is 60 N against 17.5 kg · 9.81 m/s²: asin(0.3495) = 20.46°
    assert lim.mass == pytest.approx(17.5)
    assert lim.drive_torque == pytest.approx(6.0)
    assert lim.climb == pytest.approx(math.degrees(math.asin(60 / (17.5 * 9.81))), abs=1e-6)
    assert lim.climb == lim.drive < lim.grip < lim.tip
    # weaker grip or a higher centre of mass take over
    assert slope_limits_of(17.5, 0.1, 6.0, 0.2, 1.0, 0.14, 0.25).climb == pytest.approx(
        math.degrees(math.atan(0.2))
    )
    assert slope_limits_of(17.5, 0.1, 60.0, 1.0, 1.0, 0.5, 0.25).climb == pytest.approx(
        math.degrees(math.atan2(0.25, 0.5))
    )


@pytest.mark.parametrize("delta, climbs", [(-3.0, True), (3.0, False)])
def test_robot_climbs_just_below_its_computed_slope_limit_and_fails_just_above(delta, climbs):
    slope = robot_slope_limits().climb + delta
    sim = _ramp(slope)
    sim.run(14.0)
    _, poses = sim.trajectory_array()
    x = poses[:, 0, 0]
    if climbs:
        assert x[-1] > 24.0  # more than 12 m up the ramp, still going
        assert x[-1] - x[-20] > 0.5
    else:
        assert x.max() < 14.0  # stalls within 2 m of the ramp's foot
        assert x[-1] < x.max() - 0.1 and x[-1] < x[-20]  # and slides back


def test_default_slope_limit_is_the_robots_and_an_explicit_value_wins(tmp_path):
    derived = with_robot_limits(default_scenario())
    assert derived.sensors.slope_limit == pytest.approx(robot_slope_limits().climb, abs=0.01)
    explicit = with_robot_limits(default_scenario(["sensors.slope_limit=30.0"]))
    assert explicit.sensors.slope_limit == 30.0
    sim = Simulation(default_scenario(["swarm.count=1", "run.duration=0.1"]))
    assert sim.scenario.sensors.slope_limit == derived.sensors.slope_limit  # what ran


class _Downhill:
    """A brain stand-in that pulls at full force along +x through the low-level controller."""

    def __init__(self, drive: DiffDriveParams) -> None:
        self.drive = drive
        self.force = np.array([100.0, 0.0, 0.0])

    def step(self, perception, inbox=()):
        return ControlOutput(command_from_force(self.force, perception, self.drive))


def test_low_level_controller_holds_max_speed_downhill():
    """On an 18° downhill (holdable: below the 20.5° limit) the wheel servo yields under
    gravity and the robot runs faster than commanded; the speed hold brakes it back. At
    physics_dt = 5 ms: at the default 20 ms the robot hops on hfield slopes (thesis-notes)."""
    slope = 18.0
    scenario = default_scenario(
        [
            "swarm.count=1",
            "swarm.start='fixed'",
            "swarm.positions=[[5.0, 20.0]]",
            "swarm.start_yaw=0.0",
            "world.size=60.0",
            "world.obstacles.walls=false",
            "run.physics_dt=0.005",
        ]
    )
    xs = np.linspace(0, 60, 241)
    ramp = Terrain((0.0, 0.0, 60.0, 60.0), np.tile(-np.tan(math.radians(slope)) * xs, (241, 1)))
    free = DiffDriveParams(max_speed=2.5, speed_hold_gain=0.0)
    held = DiffDriveParams(max_speed=2.5)
    mean = []
    for drive in (free, held):
        sim = Simulation(
            scenario, controller_factory=lambda i, s, d, r, dr=drive: _Downhill(dr), terrain=ramp
        )
        sim.run(8.0)
        t, poses = sim.trajectory_array()
        p = poses[:, 0, :3]
        v = np.linalg.norm(np.diff(p, axis=0), axis=1) / np.diff(t)
        mean.append(float(np.mean(v[t[1:] > 3.0])))  # at steady speed
        assert p[-1, 0] > 20.0  # drove on down the ramp
    assert mean[0] > 2.55  # the wheel servo yields under gravity: 2.57 m/s
    assert mean[1] < mean[0] - 0.02 and mean[1] < 2.55  # the hold brakes it: 2.54 m/s


def test_a_task_on_a_mesa_too_steep_to_climb_is_reported_unreachable():
    """A task on a 5 m mesa with 45° sides: no passable ground within its arrival radius
    connects to the robot; a task on the plain is reachable."""
    scenario = default_scenario(
        [
            "swarm.count=1",
            "swarm.start='fixed'",
            "swarm.positions=[[20.0, 50.0]]",
            "tasks.deployment='fixed'",
            "tasks.specs=[{kind='uncorrelated', count=2, execution_time=30.0, "
            "positions=[[70.0, 50.0], [30.0, 20.0]]}]",
        ]
    )
    xs = np.linspace(0, 100, 201)
    gx, gy = np.meshgrid(xs, xs)
    r = np.hypot(gx - 70.0, gy - 50.0)
    mesa = Terrain((0.0, 0.0, 100.0, 100.0), np.clip(13.0 - r, 0.0, 5.0))  # top radius 8 m
    sim = Simulation(
        scenario, controller_factory=lambda i, s, d, r: ConstantWheels(0.0, 0.0), terrain=mesa
    )
    result = sim.run(0.5)
    unreachable = result.summary["tasks"]["unreachable"]
    assert [u["position"][:2] for u in unreachable] == [[70.0, 50.0]]
    gentle = Terrain((0.0, 0.0, 100.0, 100.0), np.clip(0.2 * (25.0 - r), 0.0, 5.0))  # 11° sides
    sim = Simulation(
        scenario, controller_factory=lambda i, s, d, r: ConstantWheels(0.0, 0.0), terrain=gentle
    )
    assert sim.run(0.5).summary["tasks"]["unreachable"] == []


def test_a_task_inside_a_closed_ring_of_obstacles_is_unreachable():
    from mjswarm.world import obstacles as obstacle_lib
    from mjswarm.world.reachability import reachable_grid, reachable_points

    flat = Terrain.flat((0.0, 0.0, 40.0, 40.0), 0.5)
    angles = np.linspace(0, 2 * np.pi, 24, endpoint=False)
    ring = [
        obstacle_lib.Primitive(
            "cylinder", (30 + 5 * np.cos(a), 20 + 5 * np.sin(a)), (1.0, 1.0), 1.0
        )
        for a in angles
    ]
    grid = reachable_grid(flat, 20.0, ring, np.array([[5.0, 5.0]]), 0.45)
    inside, outside = reachable_points(flat, grid, np.array([[30.0, 20.0], [10.0, 30.0]]), 1.0)
    assert not inside and outside
