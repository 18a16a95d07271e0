"""The plain-float paths of obstacle avoidance, robot separation and the physical situation give
the same values, bit for bit, as the numpy formulations they replaced (issue 8)."""

from __future__ import annotations

import numpy as np
import pytest

from controllers.behaviors.base import Stimulus
from controllers.behaviors.obstacle_avoidance import (
    _spread,
    _vander,
    boundary_points,
    boundary_tangent,
)
from controllers.behaviors.physical_situation import PhysicalSituation
from controllers.behaviors.robot_separation import RobotSeparation
from controllers.fields import FieldParams, point_distances, summed_force, vector_length
from mjswarm.types import Perception, RobotDetections


def numpy_boundary_points(points_xy: np.ndarray, nearest: int, n: int, gap: float) -> np.ndarray:
    """The numpy formulation: stable argsort, pairwise link matrix, frontier expansion."""
    rel = points_xy - points_xy[nearest]
    d0 = np.sqrt(np.add.reduce(rel * rel, axis=1))
    order = np.argsort(d0, kind="stable")[: max(4 * n, n + 1)]
    pts = points_xy[order]
    pair = pts[:, None, :] - pts[None, :, :]
    link = np.sqrt(np.add.reduce(pair * pair, axis=2)) <= gap
    member = np.zeros(len(pts), dtype=bool)
    member[0] = True
    frontier = member.copy()
    while frontier.any():
        reach = link[frontier].any(axis=0) & ~member
        member |= reach
        frontier = reach
    return order[member][:n]


def numpy_boundary_tangent(points_xy: np.ndarray, robot_xy: np.ndarray) -> np.ndarray:
    """The numpy formulation of the cubic fit (np.ptp, np.vander)."""
    p0 = points_xy[0]
    v = robot_xy - p0
    nv = vector_length(v)
    v = v / nv if nv > 1e-9 else np.array([0.0, 1.0])
    u = np.array([v[1], -v[0]])
    rel = points_xy - p0
    a, b = rel @ u, rel @ v
    slope = 0.0
    spread = float(np.ptp(a)) if len(a) else 0.0
    if len(a) >= 2 and spread > 1e-6:
        deg = min(3, len(a) - 1)
        vander = np.vander(a / spread, deg + 1, increasing=True)
        coef, *_ = np.linalg.lstsq(vander, b, rcond=None)
        slope = float(coef[1]) / spread
    t = u + slope * v
    return t / vector_length(t)


def random_particles(rng: np.random.Generator) -> np.ndarray:
    """Obstacle particles (k, 2) m: clustered, sometimes on a 0.1 m grid (distance ties)."""
    k = int(rng.integers(1, 40))
    pts = rng.standard_normal((k, 2)) * rng.choice([0.3, 1.0, 3.0])
    return np.round(pts, 1) if rng.random() < 0.3 else pts


def test_boundary_points_match_the_numpy_link_matrix():
    rng = np.random.default_rng(1)
    for _ in range(2000):
        pts = random_particles(rng)
        nearest = int(rng.integers(len(pts)))
        n = int(rng.integers(1, 10))
        gap = float(rng.choice([0.0, 0.3, 1.0, 2.0]))
        got = boundary_points(pts, nearest, n, gap)
        want = numpy_boundary_points(pts, nearest, n, gap)
        assert got.dtype == want.dtype and got.tolist() == want.tolist()


def test_boundary_tangent_matches_the_numpy_fit():
    rng = np.random.default_rng(2)
    for _ in range(2000):
        pts = random_particles(rng)
        robot = rng.standard_normal(2) * 2.0
        got = boundary_tangent(pts, robot)
        assert got.tobytes() == numpy_boundary_tangent(pts, robot).tobytes()


@pytest.mark.parametrize("deg", [1, 2, 3])
def test_vander_and_spread_match_numpy(deg):
    xs = np.random.default_rng(deg).standard_normal(9)
    assert _vander(xs.tolist(), deg).tobytes() == np.vander(xs, deg + 1, increasing=True).tobytes()
    assert _spread(xs.tolist()) == float(np.ptp(xs))
    assert _spread([]) == 0.0 and np.isnan(_spread([1.0, float("nan"), 2.0]))


def perception(**kw) -> Perception:
    base = dict(
        robot_id=0,
        time=0.0,
        position=np.zeros(3),
        yaw=0.0,
        heading=np.array([1.0, 0.0, 0.0]),
        velocity=np.zeros(3),
        terrain_normal=np.array([0.0, 0.0, 1.0]),
        primary_type=0,
        has_comm_unit=False,
    )
    return Perception(**(base | kw))


def test_robot_separation_matches_the_numpy_filter():
    params = FieldParams(40.0, 11.0, 10.0, 2.0, 5.5, 6.0)
    rng = np.random.default_rng(3)
    for _ in range(1000):
        k = int(rng.integers(1, 40))
        me = rng.standard_normal(3)
        others = me + rng.standard_normal((k, 3)) * np.array([4.0, 4.0, 0.1])
        rsdsr = float(rng.choice([3.0, 8.0, 100.0]))
        seen = RobotDetections(np.arange(k), others, np.zeros(k))
        out = RobotSeparation(params, rsdsr).respond(Stimulus(perception(position=me, robots=seen)))
        diff = me - others
        dist = point_distances(diff)
        near = dist <= rsdsr
        if not near.any():
            assert not out.triggered and not out.info
            continue
        force, felt = summed_force(diff[near], dist[near], params)
        assert out.force.tobytes() == force.tobytes() and out.triggered == felt
        assert out.info == {"nearest": float(dist[near].min()), "count": float(near.sum())}


def test_physical_situation_rim_speed_is_the_mean_absolute_wheel_speed():
    ps = PhysicalSituation(np.random.default_rng(0), 5.0, 0.5, 0.3, 10.0, (10, 10, 10), 0.1)
    wheels = np.array([-0.3, 0.7])
    ps.update(perception(wheel_speeds=wheels), exempt=False)
    assert ps.history[-1][3] == 0.5 * float(np.abs(wheels).sum()) * 0.1
