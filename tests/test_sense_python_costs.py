"""The robot detector orders its readings with one argsort of a combined key instead of
``np.lexsort``: the same order, checked on random inputs (faults, coincident robots, crowds).
"""

from __future__ import annotations

import numpy as np
import pytest

from mjswarm.scenario import default_scenario
from mjswarm.sensors import Sensors, _row_norms
from mjswarm.sim import Simulation
from mjswarm.types import NO_ROBOTS, RobotDetections
from tests.helpers import ConstantWheels


@pytest.fixture(scope="module")
def crowd() -> Simulation:
    """60 robots at random starts in a 10.5 % obstacle field (not run)."""
    scenario = default_scenario(
        ["swarm.count=60", "swarm.start='random'", "world.obstacles.density=0.105", "run.seed=4"]
    )
    return Simulation(scenario, controller_factory=lambda i, s, d, r: ConstantWheels(1.0, 1.0))


def _plain_robots(sensors: Sensors, origins: np.ndarray) -> list[RobotDetections]:
    """The robot detector as written with ``np.lexsort`` (the reference)."""
    from mjswarm.sensors import _pairs_within

    pairs = _pairs_within(origins[:, :2], sensors.cfg.rsdsr)
    if len(pairs) == 0:
        return [NO_ROBOTS] * sensors.n
    pairs = pairs[sensors._segment_clear(origins[pairs[:, 0]], origins[pairs[:, 1]])]
    a, b = pairs[:, 0], pairs[:, 1]
    dist = _row_norms(origins[a] - origins[b])
    ok = sensors.health.robot_ok
    seer = np.concatenate([a[ok[a]], b[ok[b]]])
    seen = np.concatenate([b[ok[a]], a[ok[b]]])
    dist = np.concatenate([dist[ok[a]], dist[ok[b]]])
    order = np.lexsort((seen, seer))
    seer, seen, dist = seer[order], seen[order], dist[order]
    counts = np.bincount(seer, minlength=sensors.n)
    ends = np.cumsum(counts)
    return [
        RobotDetections(seen[e - c : e], origins[seen[e - c : e]], dist[e - c : e])
        if c
        else NO_ROBOTS
        for e, c in zip(ends.tolist(), counts.tolist(), strict=True)
    ]


@pytest.mark.parametrize("spread", [6.0, 25.0, 100.0])
def test_robot_detector_orders_readings_as_lexsort_does(crowd, spread):
    rng = np.random.default_rng(int(spread))
    sensors = crowd.sensors
    n = sensors.n
    for trial in range(6):
        origins = np.column_stack([rng.uniform(0, spread, (n, 2)), rng.uniform(0, 0.4, n)])
        if trial % 2:
            origins[rng.integers(0, n, n // 4)] = origins[0]  # coincident robots
        sensors.health.robot_ok = rng.random(n) > (0.3 if trial % 3 else 0.0)
        got, want = sensors.robots(origins), _plain_robots(sensors, origins)
        for g, w in zip(got, want, strict=True):
            for field in ("ids", "positions", "distances"):
                a, b = getattr(g, field), getattr(w, field)
                assert a.dtype == b.dtype and a.shape == b.shape
                assert a.tobytes() == b.tobytes()
    sensors.health.robot_ok = np.ones(n, bool)
