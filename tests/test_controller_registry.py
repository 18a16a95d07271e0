"""The simulator knows controllers only through the registry: ``controller.name`` picks a
registered one, which gets its setup and steps every robot; faults reach it as device health
in its perception; the run's allocation metrics come from the observer it exposes."""

from __future__ import annotations

import json

import numpy as np
import pytest

from mjswarm import controller_registry
from mjswarm.cli import EXIT_BAD_INPUT, main
from mjswarm.config_schema import ScenarioError
from mjswarm.scenario import default_scenario
from mjswarm.sim import Simulation
from mjswarm.types import ControlOutput, WheelCommand

KINEMATIC = ['run.dynamics="kinematic"', "world.obstacles.walls=false", "tasks.specs=[]"]


def test_the_project_controllers_are_registered_by_their_entry_points():
    assert {"behavior", "waypoint", "wander"} <= set(controller_registry.registered())


def test_an_unknown_controller_name_is_a_scenario_error_listing_the_registered_ones():
    sc = default_scenario(['controller.name="no_such_brain"'])
    with pytest.raises(ScenarioError) as err:
        Simulation(sc)
    assert err.value.key == "controller.name"
    text = str(err.value)
    assert "no_such_brain" in text and "'behavior'" in text and "'waypoint'" in text


def test_an_unknown_controller_name_exits_2_with_one_error_line(tmp_path, capsys):
    code = main(["run", "--set", 'controller.name="no_such_brain"', "--out", str(tmp_path)])
    assert code == EXIT_BAD_INPUT
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error:") and "controller.name" in err[0]
    assert not (tmp_path / "summary.json").exists()


class _Turn:
    """Turns in place, left wheel back, right wheel forward (rad/s)."""

    def __init__(self, speed: float) -> None:
        self.speed = speed

    def step(self, perception, inbox=()):
        return ControlOutput(WheelCommand(-self.speed, self.speed))


class _Counted:
    """An observer reporting fixed allocation counts and fitness sums."""

    def __init__(self, allocated, managed, net) -> None:
        self.allocated, self.managed, self.net = allocated, managed, net

    def allocation_counts(self):
        return np.array(self.allocated), np.array(self.managed)

    def fitness_sums(self):
        return np.array(self.net, dtype=float)


class _TurningSwarm:
    def __init__(self, setup: controller_registry.SwarmSetup, observer) -> None:
        self.setup = setup
        self.controllers = [_Turn(2.0 + i) for i in range(setup.n)]
        self.observer = observer
        self.ticks = 0

    def step(self, perceptions, inboxes):
        self.ticks += 1
        robots = zip(self.controllers, perceptions, inboxes, strict=True)
        return [c.step(p, box) for c, p, box in robots]


@pytest.fixture
def turning(monkeypatch):
    """Register a ``turning`` controller for one test; returns the swarms it built."""
    built = []
    observer = _Counted([3, 0], [1, 2], [-1.0, 5.0])

    def factory(setup):
        built.append(_TurningSwarm(setup, observer))
        return built[-1]

    controller_registry.registered()  # the installed ones first, so the fixture undoes only its own
    monkeypatch.setitem(controller_registry._registered, "turning", factory)
    return built


def test_a_registered_controller_gets_its_setup_and_drives_every_robot(turning, tmp_path):
    sc = default_scenario(
        KINEMATIC + ['controller.name="turning"', "swarm.count=2", "run.duration=2"]
    )
    sim = Simulation(sc)
    (team,) = turning
    assert team.setup.scenario is sim.scenario and team.setup.n == 2
    assert team.setup.drive == sim.drive and team.setup.primary_types == (0, 0)
    start = sim.backend.state()
    result = sim.run()
    end = sim.backend.state()
    assert team.ticks == 20
    # turning in place: the robots stay where they are and turn left, robot 1 faster
    assert np.allclose(end.position[:, :2], start.position[:, :2], atol=0.05)
    turned = np.angle(np.exp(1j * (end.yaw - start.yaw)))
    assert 0 < turned[0] < turned[1]
    # the summary's allocation numbers are the observer's
    robots = result.summary["robots"]
    assert [r["tasks_allocated"] for r in robots] == [3, 0]
    assert [r["tasks_managed"] for r in robots] == [1, 2]
    assert robots[0]["excluded_intervals"] == [[0.1, 2.0]]  # F_success − F_failure < 0 all run
    assert robots[1]["excluded_intervals"] == []
    assert robots[0]["allocation_times"] == [0.1] * 4
    sim.save_outputs(tmp_path, result)
    assert json.loads((tmp_path / "summary.json").read_text())["robots"][1]["tasks_managed"] == 2


def test_a_controller_without_observer_reports_no_allocation():
    sc = default_scenario(KINEMATIC + ['controller.name="waypoint"', "swarm.count=2"])
    sim = Simulation(sc)
    assert sim.team.observer is None
    result = sim.run(1.0)
    assert all(r["tasks_allocated"] == 0 == r["tasks_managed"] for r in result.summary["robots"])
    assert all(r["excluded_intervals"] == [] for r in result.summary["robots"])


class _Locks:
    """Recorder: each tick's perceived target-lock health of every robot."""

    def __init__(self) -> None:
        self.t, self.ok = [], []

    def on_start(self, sim):
        pass

    def on_tick(self, sim, tick):
        self.t.append(tick.perceptions[0].time)  # s, when the tick's perceptions were sensed
        self.ok.append([p.target_lock_ok for p in tick.perceptions])

    def on_end(self, sim, result):
        pass


def test_a_target_lock_fault_reaches_the_controller_as_device_health_in_its_perception():
    fault = '{robot=0, kind="target_lock", start=1.0, stop=2.0}'
    sc = default_scenario(KINEMATIC + ["swarm.count=2", "run.duration=3", f"faults=[{fault}]"])
    locks = _Locks()
    sim = Simulation(sc, recorders=[locks])
    sim.run()
    # tick k's perception is sensed before its decision; faults switch after it (actuate), so
    # the unit is out for the decisions sensed from 1.1 s to 2.0 s
    sensed = np.array(locks.t)
    ok = np.array(locks.ok)
    inside = (sensed > 1.0 + 1e-9) & (sensed <= 2.0 + 1e-9)
    assert not ok[inside, 0].any() and ok[~inside, 0].all()
    assert ok[:, 1].all()  # the other robot's unit works throughout
    assert not any(hasattr(p, "lock_ok") for p in sim.team.planners)  # nothing patched in
