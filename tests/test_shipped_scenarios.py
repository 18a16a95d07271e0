"""Every file in scenarios/ runs for 60 s of simulated time and does what its description says.

Runs use the kinematic backend (the thesis's own model, cheap; every shipped scenario allows
it). Fault windows are moved into the 60 s (10-50 s) so the fault is seen switching on and off.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from mjswarm.scenario import load_scenario
from mjswarm.sim import Simulation
from mjswarm.world.obstacles import covered_fraction

SCENARIOS = Path(__file__).resolve().parent.parent / "scenarios"
FAULT_ON, FAULT_OFF, DURATION = 10.0, 50.0, 60.0

# What each file's description promises: obstacle density, relief, tasks, completed tasks.
PROMISES = {
    "obstacle_dense.toml": {"density": 0.105, "tasks": True, "completes": True},
    "hills_mesh.toml": {"relief": True, "tasks": True, "completes": True},
    "real_terrain.toml": {"relief": True, "tasks": True},
    "fault_motor_degradation.toml": {"tasks": True},
    "fault_obstacle_avoidance.toml": {"density": 0.105, "tasks": True},
    "fault_one_wheel.toml": {"tasks": True},
    "fault_target_lock.toml": {"tasks": True},
}


def test_every_shipped_scenario_has_its_promises_listed():
    assert sorted(p.name for p in SCENARIOS.glob("*.toml")) == sorted(PROMISES)


class FaultProbe:
    """Records, at the middle of the fault window and after it, the channels faults change."""

    def __init__(self) -> None:
        self.seen: dict[str, dict] = {}

    def on_start(self, sim) -> None:
        pass

    def on_tick(self, sim, tick) -> None:
        key = (
            "during"
            if abs(tick.time - 30.0) < 1e-6
            else "after"
            if abs(tick.time - 55.0) < 1e-6
            else None
        )
        if key:
            self.seen[key] = {
                "faulty": sim.faulty.copy(),
                "speed_scale": sim.backend.speed_scale.copy(),
                "range_scale": sim.sensors.health.obstacle_range_scale.copy(),
                "lock_blocked": ~sim.sensors.health.target_lock_ok,
            }

    def on_end(self, sim, result) -> None:
        pass


def _expected_change(fault) -> tuple[str, float]:
    """The channel a fault changes and the value it takes on the faulty robot."""
    if fault.kind == "motor_degradation":
        return "speed_scale", fault.magnitude
    if fault.kind == "obstacle_avoidance":
        return "range_scale", fault.magnitude
    if fault.kind == "target_lock":
        return "lock_blocked", 1.0
    raise AssertionError(f"no probe for fault kind {fault.kind}")


@pytest.mark.parametrize("name", sorted(PROMISES))
def test_shipped_scenario_does_what_it_says(name):
    promise = PROMISES[name]
    scenario = load_scenario(SCENARIOS / name, ["run.dynamics='kinematic'"])
    assert scenario.description and scenario.name
    faults = tuple(dataclasses.replace(f, start=FAULT_ON, stop=FAULT_OFF) for f in scenario.faults)
    scenario = dataclasses.replace(scenario, faults=faults)
    probe = FaultProbe()
    sim = Simulation(scenario, recorders=[probe])

    if "density" in promise:
        fraction = covered_fraction(sim.world.obstacles, sim.world.region, cell=0.5)
        assert fraction == pytest.approx(promise["density"], abs=0.01)
    if promise.get("relief"):
        assert sim.world.terrain.zmax - sim.world.terrain.zmin > 1.0

    result = sim.run(DURATION)
    assert result.status == "ok", result.reason
    tasks = result.summary["tasks"]
    if promise.get("tasks"):
        assert tasks["spawned"] >= 1 and tasks["active"] >= 1
    if promise.get("completes"):
        assert tasks["completed_tasks"] >= 1

    for fault, window in zip(scenario.faults, result.summary["faults"], strict=True):
        assert window["applied_at"] == pytest.approx(FAULT_ON)
        assert window["restored_at"] == pytest.approx(FAULT_OFF)
        channel, value = _expected_change(fault)
        during, after = probe.seen["during"], probe.seen["after"]
        assert during["faulty"][fault.robot] and not after["faulty"][fault.robot]
        assert np.min(during[channel][fault.robot]) == pytest.approx(value)
        assert np.min(after[channel][fault.robot]) == pytest.approx(
            0.0 if channel == "lock_blocked" else 1.0
        )
