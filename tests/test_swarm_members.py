"""The swarm's tick gathers each group's controllers (issue 18): brains listed among other
controllers, in any order, get the outputs they get in a list of brains alone."""

from __future__ import annotations

import numpy as np

from controllers.lowlevel import DiffDriveParams
from controllers.swarm import Swarm
from controllers.waypoint import WaypointController
from mjswarm.bench import bench_scenario
from mjswarm.sim import Simulation


def test_brains_among_other_controllers_get_what_they_get_in_a_list_of_brains():
    n, order = 6, [3, 0, 5, 1, 4, 2]
    plain, mixed = Simulation(bench_scenario(n, 2.0)), Simulation(bench_scenario(n, 2.0))
    walker = WaypointController([(10.0, 10.0)], DiffDriveParams())
    together, among = Swarm(), Swarm()
    for _ in range(15):
        perceptions = plain.detect(plain.backend.state())
        want = together.step(plain.controllers, perceptions, [()] * n)
        perceived = mixed.detect(mixed.backend.state())
        controllers = [mixed.controllers[i] for i in order]
        controllers.insert(2, walker)  # another controller between the brains
        seen = [perceived[i] for i in order]
        seen.insert(2, perceived[0])
        got = among.step(controllers, seen, [()] * (n + 1))
        assert got[2].activity == {"waypoint": 0.0}
        del got[2]
        for i, out in zip(order, got, strict=True):
            assert out.force.tobytes() == want[i].force.tobytes()
            assert out.wheels == want[i].wheels and out.role == want[i].role
            assert out.activity == want[i].activity and out.fitness == want[i].fitness
    assert len({np.round(o.force, 6).tobytes() for o in want}) > 1  # the robots differ
