"""The primary sensor's line of sight (§5.5): terrain only (the thesis's model, the default) or
terrain and obstacles (a realistic option)."""

from __future__ import annotations

import pytest
from helpers import ConstantWheels, one_robot

WALL = 'world.obstacles.items=[{shape="box", position=[54.0, 50.0], size=[0.5, 6.0]}]'
SOURCE = 'tasks.specs=[{kind="uncorrelated", count=1, positions=[[58.0, 50.0]]}]'


@pytest.mark.parametrize(("los", "seen"), [("terrain", True), ("terrain_and_obstacles", False)])
def test_a_source_behind_a_wall_is_seen_only_when_obstacles_do_not_block_the_sensor(los, seen):
    sim = one_robot(
        [
            WALL,
            SOURCE,
            'tasks.deployment="fixed"',
            "world.obstacles.clearance=0.0",
            "sensors.noise=0.0",
            f'sensors.primary_los="{los}"',
        ],
        ConstantWheels(0.0, 0.0),
    )
    p = sim.detect(sim.backend.state())[0]
    assert (len(p.targets) == 1) == seen  # 8 m ahead, behind a 6 m wall 4 m ahead
    if seen:
        assert p.targets[0].distance == pytest.approx(8.0, abs=0.3)
