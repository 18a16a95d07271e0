"""The small-swarm paths of the sensors give what the general ones give, bit for bit.

At 5-20 robots a tick's sensing is mostly fixed per-call cost, so a few steps take shortcuts
(BENCHMARKS.md): the robot detector pairs up to ``PAIRS_BY_HAND_UP_TO`` robots in Python
floats instead of a cKDTree, the task sources' type and task groups are kept
while the sources are the same, level terrain fills its normals directly, and
``ObstacleRays.segment_clear`` skips copies when every segment needs a cast. Each is checked here against
the general path on random and boundary inputs.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial import cKDTree

import mjswarm.sensor_geometry as sensor_geometry
from mjswarm.scenario import default_scenario
from mjswarm.sensor_geometry import pairs_by_hand, pairs_within
from mjswarm.sensors import SENSOR_HEIGHT, TaskSourceView
from mjswarm.sim import Simulation
from mjswarm.types import TargetDetection, TaskKind
from mjswarm.world.terrain import Terrain
from tests.helpers import ConstantWheels


@pytest.fixture(scope="module")
def small_sim() -> Simulation:
    """8 robots in a 10.5 % obstacle field with walls (not run)."""
    sc = default_scenario(
        [
            "swarm.count=8",
            "swarm.start='random'",
            "world.obstacles.density=0.105",
            "run.seed=4",
        ]
    )
    return Simulation(sc, controller_factory=lambda i, s, d, r: ConstantWheels(3.0, 4.0))


def _tree_pairs(xy: np.ndarray, r: float) -> set[tuple[int, int]]:
    return set(map(tuple, cKDTree(xy).query_pairs(r, output_type="ndarray").tolist()))


def test_pairs_by_hand_are_the_trees_pairs() -> None:
    rng = np.random.default_rng(0)
    for trial in range(300):
        n = int(rng.integers(1, sensor_geometry.PAIRS_BY_HAND_UP_TO + 1))
        xy = rng.uniform(0, rng.choice([5.0, 20.0, 60.0]), (n, 2))
        if trial % 4 == 0 and n > 1:
            xy[1] = xy[0]  # coincident robots
        pairs = pairs_within(xy, 8.0)
        assert pairs.dtype == np.intp and pairs.shape[1:] == (2,)
        assert np.all(pairs[:, 0] < pairs[:, 1])
        assert set(map(tuple, pairs.tolist())) == _tree_pairs(xy, 8.0)


def test_pairs_near_the_range_or_not_finite_are_left_to_the_tree() -> None:
    r = 8.0
    on_edge = np.array([[0.0, 0.0], [r, 0.0], [30.0, 30.0]])
    assert pairs_by_hand(on_edge.tolist(), r * r) is None
    assert set(map(tuple, pairs_within(on_edge, r).tolist())) == _tree_pairs(on_edge, r)
    nan = np.array([[0.0, 0.0], [np.nan, 1.0], [1.0, 1.0]])
    assert pairs_by_hand(nan.tolist(), r * r) is None
    many = np.random.default_rng(1).uniform(0, 30, (sensor_geometry.PAIRS_BY_HAND_UP_TO + 5, 2))
    assert set(map(tuple, pairs_within(many, r).tolist())) == _tree_pairs(many, r)
    assert pairs_within(np.zeros((1, 2)), r).shape == (0, 2)


def test_rows_at_sends_points_outside_or_not_finite_to_every_geom(small_sim) -> None:
    """A point inside the tiled region casts on its tile's row; one on or past the far edge,
    before the near edge, not finite, or asking for the full row, on every geom's row."""
    s = small_sim.sensors
    for tiles in (s.rays.tiles, s.rays.segment_tiles):
        x0, y0 = tiles.x0, tiles.y0
        x1, y1 = x0 + tiles.nx * tiles.size, y0 + tiles.ny * tiles.size
        xy = np.array(
            [
                [x0, y0],
                [np.nextafter(x1, -np.inf), np.nextafter(y1, -np.inf)],
                [x1, y0 + 1.0],
                [x0 - 0.01, y0 + 1.0],
                [np.nan, 3.0],
                [np.inf, 3.0],
                [x0 + 1.0, -np.inf],
                [x0 + 1.0, y0 + 1.0],
            ]
        )
        full = np.zeros(len(xy), bool)
        full[-1] = True
        rows = tiles.rows_at(xy, full)
        assert rows[0] == 0 and rows[1] == tiles.nx * tiles.ny - 1
        assert np.all(rows[2:] == tiles.full_row)


def test_level_normals_and_line_of_sight_shapes() -> None:
    flat = Terrain.flat((0.0, 0.0, 10.0, 10.0), 1.0, z=2.0)
    x = np.linspace(0, 10, 7)
    for nx, ny in ((x, x), (x, 3.0), (1.0, 2.0), (x.reshape(7, 1), x)):
        n = flat.normal(nx, ny)
        shape = np.broadcast_shapes(np.shape(nx), np.shape(ny))
        assert n.shape == (*shape, 3) and n.flags.writeable
        assert np.array_equal(n, np.broadcast_to([-0.0, -0.0, 1.0], n.shape))
        assert np.all(np.signbit(n[..., :2]))
    p1 = np.array([[1.0, 1.0, 1.0], [5.0, 5.0, 3.0]])
    assert flat.line_of_sight(np.array([0.0, 0.0, 3.0]), p1).tolist() == [False, True]


def _view(sources: list[tuple[int, int, TaskKind]], rng: np.random.Generator) -> TaskSourceView:
    """A fresh view of sources given as (sensor type, root id, kind), at random positions."""
    pos = rng.uniform(40, 60, (len(sources), 3))
    pos[:, 2] = 0.3
    dets = [
        TargetDetection(j, root, kind, typ, 1, 5.0, 0, True, pos[j], 0.0)
        for j, (typ, root, kind) in enumerate(sources)
    ]
    return TaskSourceView(pos, dets)


def test_source_groups_follow_the_sources(small_sim) -> None:
    s = small_sim.sensors
    rng = np.random.default_rng(3)
    kinds = list(TaskKind)
    for _ in range(40):
        k = int(rng.integers(1, 6))
        src = [
            (int(rng.integers(0, 2)), int(rng.integers(0, 3)), kinds[int(rng.integers(0, 4))])
            for _ in range(k)
        ]
        for _ in range(2):  # the second call reuses the kept groups
            serves, same = s._source_groups(_view(src, rng).detections)
            types = np.array([t for t, _, _ in src])
            roots = np.array([r for _, r, _ in src])
            assert np.array_equal(serves, types == s.primary_types[:, None])
            assert np.array_equal(same, roots[:, None] == roots[None, :])
            assert not serves.flags.writeable and not same.flags.writeable


def test_targets_report_the_sources_kind_and_distance(small_sim) -> None:
    s = small_sim.sensors
    rng = np.random.default_rng(4)
    src = [(0, 0, TaskKind.CORRELATED), (0, 1, TaskKind.UNCORRELATED), (1, 1, 2)]
    view = _view(src, rng)
    origins = np.repeat(view.positions[:1] + [0.5, 0.5, SENSOR_HEIGHT], s.n, axis=0)
    found = [d for dets in s.targets(origins, view) for d in dets]
    assert found
    for d in found:
        assert type(d.kind) is TaskKind and type(d.distance) is float
        assert d.kind == TaskKind(src[d.task_id][2])
        assert d.position is not view.positions[d.task_id]
        assert np.array_equal(d.position, view.positions[d.task_id])


def test_segment_clear_with_zero_length_and_culled_segments(small_sim) -> None:
    s = small_sim.sensors
    rng = np.random.default_rng(5)
    for m in (1, 3, 10, 39, 40, 80):
        p0 = np.column_stack([rng.uniform(0, 100, (m, 2)), np.full(m, 0.3)])
        p1 = p0 + np.column_stack([rng.normal(0, 6, (m, 2)), np.zeros(m)])
        p1[::3] = p0[::3]  # zero length: clear
        clear = s.rays.segment_clear(p0, p1)
        one_by_one = [s.rays.segment_clear(p0[j : j + 1], p1[j : j + 1])[0] for j in range(m)]
        assert clear.tolist() == one_by_one
        assert clear[::3].all()


def test_targets_draw_one_range_per_candidate_robot_by_robot(small_sim) -> None:
    s = small_sim.sensors
    rng = np.random.default_rng(6)
    view = _view([(0, 0, TaskKind.UNCORRELATED), (0, 1, TaskKind.CORRELATED)] * 3, rng)
    origins = view.positions[rng.integers(0, 6, s.n)] + rng.normal(0, 6, (s.n, 3))
    sigma = s.cfg.noise * s.health.noise_scale
    dist = np.linalg.norm(view.positions[None] - origins[:, None], axis=2)
    near = (s.primary_types[:, None] == 0) & (dist < (s.cfg.psr * (1 + 4 * sigma))[:, None])
    before = s.noise.drawn.copy()
    s.targets(origins, view)
    assert np.array_equal(s.noise.drawn - before, near.sum(axis=1))
    assert near.any()
