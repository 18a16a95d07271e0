"""The robot detector reports each neighbour once, robot by robot in increasing id, with its
position and distance (its readings are sorted by one combined key, not ``np.lexsort``)."""

from __future__ import annotations

import numpy as np
import pytest

from mjswarm.scenario import default_scenario
from mjswarm.sim import Simulation
from mjswarm.types import RobotDetections
from tests.helpers import ConstantWheels


@pytest.fixture(scope="module")
def crowd() -> Simulation:
    """60 robots at random starts in a 10.5 % obstacle field (not run)."""
    scenario = default_scenario(
        ["swarm.count=60", "swarm.start='random'", "world.obstacles.density=0.105", "run.seed=4"]
    )
    return Simulation(scenario, controller_factory=lambda i, s, d, r: ConstantWheels(1.0, 1.0))


@pytest.mark.parametrize("spread", [6.0, 25.0, 100.0])
def test_robot_detector_reports_each_neighbour_once_in_id_order(crowd, spread):
    rng = np.random.default_rng(int(spread))
    sensors = crowd.sensors
    n, rsdsr = sensors.n, sensors.cfg.rsdsr
    seen_any = 0
    for trial in range(6):
        origins = np.column_stack([rng.uniform(0, spread, (n, 2)), rng.uniform(0, 0.4, n)])
        if trial % 2:
            origins[rng.integers(0, n, n // 4)] = origins[0]  # coincident robots
        ok = rng.random(n) > (0.3 if trial % 3 else 0.0)
        sensors.health.robot_ok = ok
        offsets, seen, where, far = sensors.robots(origins)
        readings = [
            RobotDetections(seen[s:e], where[s:e], far[s:e])
            for s, e in zip(offsets[:-1].tolist(), offsets[1:].tolist(), strict=True)
        ]
        for i, r in enumerate(readings):
            ids = r.ids.tolist()
            assert ids == sorted(set(ids)) and i not in ids  # once each, by id, not itself
            assert not ids or ok[i]  # a failed detector sees nothing
            np.testing.assert_array_equal(r.positions, origins[r.ids])
            np.testing.assert_allclose(
                r.distances, np.linalg.norm(origins[r.ids] - origins[i], axis=1), rtol=1e-12
            )
            assert (np.hypot(*(origins[r.ids, :2] - origins[i, :2]).T) <= rsdsr + 1e-9).all()
            for j in ids:  # line of sight and range are symmetric
                assert not ok[j] or i in readings[j].ids.tolist()
            seen_any += len(ids)
    sensors.health.robot_ok = np.ones(n, bool)
    assert seen_any > 0
