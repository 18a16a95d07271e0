"""The §6.3 study's measures on a real run: a run's target reaching time is the time until its
last target was reached (not the mean over targets), NaN while one is left; its energy is the
team's."""

from __future__ import annotations

import math

import pytest

from experiments.catalog import get_experiment
from experiments.single_run import simulate
from experiments.studies.common import completion_log
from experiments.studies.target_reaching import targets
from mjswarm.scenario import default_scenario
from mjswarm.sim import Simulation

EXP = get_experiment("target-reaching")
# two targets near the robots' start at the centre, one of them 3 m away, one 9 m
NEAR = "[[53.0, 50.0], [50.0, 59.0]]"


def _measures(duration: float) -> tuple[dict[str, float], list, dict]:
    overrides = (
        *EXP.overrides,
        "swarm.count=2",
        'tasks.deployment="fixed"',
        "tasks.min_separation=0.0",
        targets(2, NEAR),
        'run.dynamics="kinematic"',
        f"run.duration={duration}",
    )
    sim = Simulation(default_scenario(list(overrides)))
    result = simulate(EXP, sim)
    values = {m.name: float(m.fn(result.summary, sim)) for m in EXP.metrics}
    return values, completion_log(result.summary, sim), result.summary


def test_reaching_time_is_until_the_last_target_and_energy_is_the_teams():
    values, log, summary = _measures(120.0)
    times = sorted(row[0] for row in log)
    assert len(times) == 2 and times[0] < times[1]  # both reached, one after the other
    assert values["reaching_time_s"] == pytest.approx(times[1])
    assert values["mean_reaching_time_s"] < values["reaching_time_s"]
    energies = [r["energy_j"] for r in summary["robots"]]
    assert min(energies) > 0.0
    assert values["energy_j"] == pytest.approx(sum(energies))
    assert values["energy_per_robot_j"] == pytest.approx(sum(energies) / 2)


def test_a_run_that_ends_with_a_target_left_has_no_reaching_time():
    values, log, _ = _measures(0.5)  # too short to reach the farther target
    assert len(log) < 2 and math.isnan(values["reaching_time_s"])
