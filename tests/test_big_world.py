"""Large swarms: the robots attached in bulk are each the robot model, standing where they were
placed; MuJoCo's arena is sized for the swarm; random starts keep their spacing."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from mjswarm.bench import BENCH_ROBOTS_PER_M2, fixed_density_size
from mjswarm.paths import ROBOT_XML
from mjswarm.robot import AXLE_HEIGHT, CHASSIS_RADIUS, ROLE_RGBA, WHEEL_RADIUS
from mjswarm.scenario import ScenarioError, default_scenario
from mjswarm.seeding import SeedStreams
from mjswarm.world import obstacles as obstacle_lib
from mjswarm.world.arena import build_world
from mjswarm.world.mujoco_memory import arena_memory

PARTS = ("chassis", "wheel_left", "wheel_right")


def _hilly_swarm(count: int = 6) -> list[str]:
    return [
        f"swarm.count={count}",
        "swarm.start='random'",
        "swarm.primary_types=[0, 1, 2]",
        "world.terrain.kind='hills'",
        "world.terrain.height=2.0",
        "world.size=40",
    ]


def test_every_robot_of_a_bulk_built_world_is_the_robot_model():
    scenario = default_scenario(_hilly_swarm())
    world = build_world(scenario, SeedStreams(4))
    m = world.compile()
    alone = mujoco.MjModel.from_xml_path(str(ROBOT_XML))
    n = scenario.swarm.count
    assert m.nu == 2 * n and m.njnt == 3 * n  # a free joint and two wheel hinges each
    wmax = scenario.swarm.max_speed / WHEEL_RADIUS
    for r in world.robots:
        root = m.body(f"{r.name}/")
        assert m.jnt_type[m.body_jntadr[root.id]] == mujoco.mjtJoint.mjJNT_FREE
        for part in PARTS:
            body, ref = m.body(f"{r.name}/{part}"), alone.body(part)
            assert body.mass[0] == ref.mass[0]
            np.testing.assert_array_equal(body.inertia, ref.inertia)
        for geom in ("chassis", "mast", "wheel_left", "wheel_right", "caster_rear", "caster_front"):
            g, ref = m.geom(f"{r.name}/{geom}"), alone.geom(geom)
            np.testing.assert_array_equal(g.size, ref.size)
            np.testing.assert_array_equal(g.friction, ref.friction)
            assert (g.contype[0], g.conaffinity[0], g.group[0]) == (
                ref.contype[0],
                ref.conaffinity[0],
                ref.group[0],
            )
        for side in ("left", "right"):
            a, ref = m.actuator(f"{r.name}/wheel_{side}"), alone.actuator(f"wheel_{side}")
            assert m.actuator_trnid[a.id, 0] == m.joint(f"{r.name}/wheel_{side}").id
            np.testing.assert_array_equal(a.gainprm[:3], ref.gainprm[:3])
            np.testing.assert_array_equal(a.ctrlrange, [-wmax, wmax])
        rgba = ROLE_RGBA[r.primary_type % len(ROLE_RGBA)]
        np.testing.assert_array_equal(m.geom(f"{r.name}/chassis").rgba, np.float32(rgba))


def test_bulk_built_robots_stand_on_the_terrain_where_and_as_they_were_placed():
    scenario = default_scenario(_hilly_swarm())
    world = build_world(scenario, SeedStreams(4))
    m = world.compile()
    d = mujoco.MjData(m)
    mujoco.mj_kinematics(m, d)
    terrain = world.terrain
    for r in world.robots:
        body = m.body(f"{r.name}/chassis").id
        pos, frame = d.xpos[body], d.xmat[body].reshape(3, 3)
        normal = terrain.normal(r.x, r.y)
        assert pos[:2] == pytest.approx([r.x, r.y], abs=1e-9)
        ground = terrain.height(r.x, r.y)
        assert pos[2] == pytest.approx(ground + (AXLE_HEIGHT + 0.005) / normal[2], abs=1e-9)
        np.testing.assert_allclose(frame[:, 2], normal, atol=1e-9)  # chassis z on the normal
        heading = frame[:, 0]
        assert math.atan2(heading[1], heading[0]) == pytest.approx(r.yaw, abs=1e-9)


def test_robot_bodies_come_before_the_task_markers_and_after_the_scenery():
    scenario = default_scenario(["swarm.count=3", "world.obstacles.density=0.05"])
    world = build_world(scenario, SeedStreams(0), marker_count=2)
    m = world.compile()
    robot_roots = [m.body(f"{r.name}/").id for r in world.robots]
    markers = [m.body(f"marker{k}").id for k in range(2)]
    assert max(robot_roots) < min(markers)
    assert robot_roots == sorted(robot_roots)


def test_mujoco_arena_is_sized_for_the_swarm_and_holds_a_crowd_in_contact():
    overrides = ["swarm.count=36", "swarm.start='center'", "swarm.spacing=0.9"]
    world = build_world(default_scenario(overrides), SeedStreams(1))
    m = world.compile()
    d = mujoco.MjData(m)
    d.ctrl[:] = 20.0  # all drive ahead, on random headings, into their neighbours
    for _ in range(150):
        mujoco.mj_step(m, d)
    chassis = {m.geom(f"{r.name}/chassis").id for r in world.robots}
    touching = sum(1 for c in d.contact[: d.ncon] if c.geom1 in chassis and c.geom2 in chassis)
    assert touching > 0  # the crowd really is in contact
    assert d.warning[mujoco.mjtWarning.mjWARN_CNSTRFULL].number == 0
    assert d.maxuse_arena < m.narena


def test_arena_holds_mujocos_broad_phase_over_many_bodies():
    """MuJoCo reserves its broad-phase buffer by the pairs of bodies (not by robots): a world
    of many bodies and no robots must still collide within the arena it is given (with only
    MEMORY_BASE_KB it cannot)."""
    k = 2500  # 25 MB of pairs, more than MEMORY_BASE_KB
    bodies = "".join(
        f'<body pos="{2 * (i % 50)} {2 * (i // 50)} 1"><geom size="0.1"/></body>' for i in range(k)
    )
    xml = (
        f'<mujoco><size memory="{arena_memory(0, k + 1)}"/><worldbody>'
        f'<geom type="plane" size="100 100 1"/>{bodies}</worldbody></mujoco>'
    )
    m = mujoco.MjModel.from_xml_string(xml)
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)  # raises if the broad phase does not fit
    assert 0 < d.maxuse_stack <= m.narena


def test_random_starts_in_a_crowded_region_keep_their_spacing_and_avoid_obstacles():
    items = "[{shape='box', position=[15.0, 15.0], size=[8.0, 6.0]}, " + (
        "{shape='cylinder', position=[30.0, 28.0], size=[7.0, 7.0]}]"
    )
    overrides = [
        "swarm.count=300",
        "swarm.start='random'",
        "world.size=45",
        f"world.obstacles.items={items}",
    ]
    scenario = default_scenario(overrides)
    world = build_world(scenario, SeedStreams(5))
    xy = np.array([[r.x, r.y] for r in world.robots])
    assert len(xy) == 300
    gaps = np.linalg.norm(xy[:, None] - xy[None], axis=2) + np.eye(len(xy)) * 1e9
    assert gaps.min() >= 4 * CHASSIS_RADIUS
    shapes = [
        p for spec in scenario.world.obstacles.items for p in obstacle_lib.shape_primitives(spec)
    ]
    assert not obstacle_lib.occupied(shapes, xy, margin=CHASSIS_RADIUS + 0.3).any()
    again = build_world(scenario, SeedStreams(5))
    assert [(r.x, r.y, r.yaw) for r in again.robots] == [(r.x, r.y, r.yaw) for r in world.robots]


def test_fixed_density_region_holds_the_benchmark_density():
    assert fixed_density_size(1000) == pytest.approx(100.0)
    for n in (200, 5000):
        assert n / fixed_density_size(n) ** 2 == pytest.approx(BENCH_ROBOTS_PER_M2)


def test_a_swarm_that_cannot_be_placed_at_random_is_refused_naming_its_count():
    scenario = default_scenario(["swarm.count=600", "swarm.start='random'", "world.size=30"])
    with pytest.raises(ScenarioError) as err:
        build_world(scenario, SeedStreams(0))
    assert err.value.key == "swarm.count"
    assert "cannot place 600 robots" in str(err.value)
