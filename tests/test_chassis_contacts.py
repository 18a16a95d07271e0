"""The kinematic backend's chassis distances (mjswarm.chassis_contacts) against MuJoCo's own
``mj_collision`` on the same world built with jointed robots: the same clearance for every
robot and the same robot pairs in contact, at random poses among boxes,
cylinders, walls and other robots."""

from __future__ import annotations

import dataclasses

import mujoco
import numpy as np
import pytest

from mjswarm.bench import bench_scenario
from mjswarm.chassis_contacts import ChassisContacts
from mjswarm.kinematic import SKIN, KinematicBackend
from mjswarm.seeding import SeedStreams
from mjswarm.world.arena import build_world
from mjswarm.world.groups import BIT_CHASSIS, BIT_OBSTACLE, GROUP_OBSTACLE

N = 40


def _worlds():
    """The bench world (walls, boxes and cylinders) with N robots, built for each backend."""
    sc = bench_scenario(N, 1.0, "kinematic")
    mocap = build_world(sc, SeedStreams(sc.run.seed))
    run = dataclasses.replace(sc.run, dynamics="mujoco")
    jointed = build_world(dataclasses.replace(sc, run=run), SeedStreams(sc.run.seed))
    return mocap, jointed


class _Reference:
    """``mj_collision`` on the jointed world: chassis and obstacle geoms only, SKIN on chassis,
    obstacle contacts of active chassis and chassis pairs with an active one."""

    def __init__(self, world) -> None:
        m = self.model = world.compile()
        self.data = mujoco.MjData(m)
        names = [r.name for r in world.robots]
        self.chassis = np.array([m.geom(f"{s}/chassis").id for s in names])
        self.root_qpos = np.array([m.jnt_qposadr[m.body_jntadr[m.body(f"{s}/").id]] for s in names])
        keep = np.zeros(m.ngeom, bool)
        keep[self.chassis] = True
        keep[m.geom_group == GROUP_OBSTACLE] = True
        m.geom_contype[~keep] = 0
        m.geom_conaffinity[~keep] = 0
        m.geom_margin[self.chassis] = SKIN
        # the mid-phase prunes by body_margin, which the compiler derived from the old margins
        m.body_margin[m.geom_bodyid[self.chassis]] = SKIN
        self.robot_of = np.full(m.ngeom, -1)
        self.robot_of[self.chassis] = np.arange(len(names))

    def clearance(self, q: np.ndarray, active: np.ndarray):
        m, d = self.model, self.data
        d.qpos[self.root_qpos[:, None] + np.arange(7)] = q
        mujoco.mj_kinematics(m, d)
        m.geom_contype[self.chassis] = np.where(active, BIT_CHASSIS, 0)
        m.geom_conaffinity[self.chassis] = np.where(active, BIT_CHASSIS | BIT_OBSTACLE, BIT_CHASSIS)
        mujoco.mj_collision(m, d)
        clear = np.full(len(self.chassis), np.inf)
        pairs = {}
        for c in range(d.ncon):
            g = d.contact.geom[c]
            dist = float(d.contact.dist[c])
            if dist >= SKIN:  # box-box points beyond the margin: no clearance the backend reads
                continue
            robots = self.robot_of[g]
            for r in robots[robots >= 0]:
                clear[r] = min(clear[r], dist)
            if (robots >= 0).all():
                key = tuple(sorted(robots.tolist()))
                pairs[key] = min(pairs.get(key, np.inf), dist)
        return clear, pairs


@pytest.fixture(scope="module")
def backends():
    mocap, jointed = _worlds()
    starts = np.array([(r.x, r.y) for r in mocap.robots])  # obstacle-free and apart
    return KinematicBackend(mocap), _Reference(jointed), starts


def test_kinematic_world_has_jointless_mocap_robots(backends):
    kin, _, _ = backends
    assert kin.model.nv == 0 and kin.model.nu == 0  # nothing to integrate or actuate
    assert (kin.mocap >= 0).all()
    assert isinstance(kin.contacts, ChassisContacts)


def test_a_mocap_robot_has_the_jointed_robots_geoms_where_it_has_them():
    mocap, jointed = _worlds()
    models = [w.compile() for w in (mocap, jointed)]
    datas = [mujoco.MjData(m) for m in models]
    for m, d in zip(models, datas, strict=True):
        mujoco.mj_kinematics(m, d)
    (km, kd), (jm, jd) = zip(models, datas, strict=True)
    parts = ("chassis", "mast", "wheel_left", "wheel_right", "caster_rear", "caster_front")
    for r in mocap.robots:
        for part in parts:
            a, b = km.geom(f"{r.name}/{part}"), jm.geom(f"{r.name}/{part}")
            np.testing.assert_array_equal(a.size, b.size)
            assert (a.type[0], a.group[0], a.contype[0], a.conaffinity[0]) == (
                b.type[0],
                b.group[0],
                b.contype[0],
                b.conaffinity[0],
            )
            np.testing.assert_allclose(kd.geom_xpos[a.id], jd.geom_xpos[b.id], atol=1e-12)
            np.testing.assert_allclose(kd.geom_xmat[a.id], jd.geom_xmat[b.id], atol=1e-12)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_clearance_equals_mj_collision_on_jointed_robots(backends, seed):
    kin, ref, _ = backends
    rng = np.random.default_rng(seed)
    seen_obstacle = seen_pair = 0
    for _ in range(60):
        xy = rng.uniform(1.0, 99.0, size=(N, 2))
        xy[: N // 2] = xy[0] + rng.normal(0.0, 0.5, size=(N // 2, 2))  # a crowd
        yaw = rng.uniform(-np.pi, np.pi, N)
        active = rng.random(N) < 0.7
        kin.place(xy, yaw)  # mocap poses, then mj_kinematics
        q = kin.poses()
        clear, pairs = kin.contacts.clearance(active)
        want_clear, want_pairs = ref.clearance(q, active)
        # the same contacts; distances to 1e-12 m (a deep box-box overlap can differ by an ULP)
        np.testing.assert_array_equal(np.isinf(clear), np.isinf(want_clear))
        np.testing.assert_allclose(clear, want_clear, rtol=0.0, atol=1e-12)
        got_pairs = {}
        if pairs:
            for a, b, dist in zip(*pairs, strict=True):
                got_pairs[tuple(sorted((int(a), int(b))))] = float(dist)
        assert got_pairs.keys() == want_pairs.keys()
        for key, dist in want_pairs.items():
            assert got_pairs[key] == pytest.approx(dist, rel=0.0, abs=1e-12)
        seen_pair += len(want_pairs)
        seen_obstacle += int(np.isfinite(want_clear).sum())
    assert seen_pair > 20 and seen_obstacle > 60  # the crowd and the field were really touched


def test_clearance_is_negative_in_an_obstacle_and_infinite_away(backends):
    kin, _, starts = backends
    box = kin.contacts.obstacles[kin.model.geom_type[kin.contacts.obstacles] == 6][0]
    cyl = kin.contacts.obstacles[kin.model.geom_type[kin.contacts.obstacles] == 5][0]
    kin.place(starts, np.zeros(N))
    clear, pairs = kin.contacts.clearance(np.ones(N, bool))
    assert np.isinf(clear).all() and not pairs
    for g in (box, cyl):
        xy = starts.copy()
        xy[0] = kin.data.geom_xpos[g, :2]  # the first robot's axle on the obstacle's axis
        kin.place(xy, np.zeros(N))
        clear, pairs = kin.contacts.clearance(np.ones(N, bool))
        assert clear[0] < 0.0
        assert np.isinf(clear[1:]).all() and not pairs


def test_an_obstacle_shape_it_cannot_measure_is_refused_by_name():
    m = mujoco.MjModel.from_xml_string(
        f"""<mujoco><worldbody>
        <geom type="sphere" size="1" pos="5 0 1" group="{GROUP_OBSTACLE}"
              contype="{BIT_OBSTACLE}" conaffinity="0"/>
        <body name="r/chassis" mocap="true" pos="0 0 0.2">
          <geom name="r/chassis" type="box" size="0.3 0.2 0.1"/>
        </body></worldbody></mujoco>"""
    )
    d = mujoco.MjData(m)
    mujoco.mj_kinematics(m, d)
    with pytest.raises(ValueError, match="boxes and cylinders, not mjGEOM_SPHERE"):
        ChassisContacts(m, d, np.array([m.geom("r/chassis").id]))
