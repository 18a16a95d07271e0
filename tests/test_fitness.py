"""Fitness functions of thesis §4.2.2.7 and their presets (Tables 6, 12)."""

import math

import numpy as np
import pytest

from controllers.planner.fitness import VALUES, FitnessRow, SwarmFitness
from controllers.planner.fitness_functions import (
    TABLE6,
    TABLE12,
    FailureParams,
    SuccessParams,
    failure_fitness,
    rate_for_half,
    success_fitness,
    x_at_fraction,
)


@pytest.mark.parametrize("F1,x_half", [(20.0, 0.01), (5.0, 0.2), (5.0, 0.15), (5.0, 25.0)])
def test_success_function_reaches_half_at_x05_and_ninety_percent_at_x09(F1, x_half):
    f1 = rate_for_half(x_half)
    assert success_fitness(x_half, F1, f1) == pytest.approx(F1 / 2)
    x09 = x_at_fraction(0.9, f1)
    assert x09 == pytest.approx(math.log(10) / f1)  # §4.2.2.7.2: x⁺_0.9 = ln 10 / f1
    assert success_fitness(x09, F1, f1) == pytest.approx(0.9 * F1)
    assert success_fitness(0.0, F1, f1) == 0.0
    assert success_fitness(1e6, F1, f1) == pytest.approx(F1)


def test_success_function_negative_side_is_bounded_by_F2():
    # Fig 38: F1 = 10, F2 = -15; x⁻_0.5 = -ln 2 / f2
    p = SuccessParams(10.0, 25.0, F2=-15.0, x_half_neg=25.0)
    assert p(-25.0) == pytest.approx(-7.5)
    assert p(-1e6) == pytest.approx(-15.0)
    assert p(25.0) == pytest.approx(5.0)


def test_failure_function_halves_after_t05_and_is_zero_before_any_failure():
    f1 = rate_for_half(500.0)
    assert failure_fitness(1000.0, None, 50.0, f1) == 0.0
    assert failure_fitness(200.0, 200.0, 50.0, f1) == pytest.approx(50.0)
    assert failure_fitness(700.0, 200.0, 50.0, f1) == pytest.approx(
        25.0
    )  # Fig 39: t0 = 200, t⁺_0.5 = t0 + 500
    assert failure_fitness(100.0, 200.0, 50.0, f1) == 0.0
    assert FailureParams(50.0, 100.0)(300.0, 200.0) == pytest.approx(25.0)  # Fig 40


def test_table6_and_table12_presets_hold_the_thesis_values():
    assert (TABLE6.target_reaching.F1, TABLE6.target_reaching.x_half) == (20.0, 0.01)
    assert (TABLE6.communication_failure.F1, TABLE6.communication_failure.t_half) == (50.0, 500.0)
    assert (TABLE6.avoidance_failure.F1, TABLE6.avoidance_failure.t_half) == (50.0, 100.0)
    assert (TABLE12.communication_failure.F1, TABLE12.avoidance_failure.F1) == (10.0, 10.0)
    for preset in (TABLE6, TABLE12):
        assert (preset.coverage.F1, preset.coverage.x_half) == (5.0, 0.15)
        assert (preset.distance.F1, preset.distance.x_half) == (5.0, 25.0)
        assert (preset.avoidance_success.F1, preset.avoidance_success.x_half) == (5.0, 0.2)
    # §4.2.2.7.4: the failure bound exceeds the sum of success bounds (F_trf + F_oas + F_c = 30)
    assert TABLE6.communication_failure.F1 > 30.0


def _robot(params, terms="all", clear_time=1.0) -> FitnessRow:
    """One robot's fitness: a swarm of one."""
    return SwarmFitness(params, 1, terms, clear_time).row(0)


def _tick(row: FitnessRow, t: float, coverage: float = 0.0, sensed=False, contact=False) -> dict:
    """One tick of ``row`` at ``t`` s; its terms after it."""
    row.update(t, sensed, contact, coverage)
    return row.terms


def test_target_reaching_frequency_of_one_per_100_s_gives_half_fitness():
    tr = _robot(TABLE12)
    _tick(tr, 0.0)
    for k in range(1, 6):
        tr.target_reached(100.0 * k)
    terms = _tick(tr, 500.0)
    assert terms["trf"] == pytest.approx(10.0)  # x = 5 / 500 s = x⁺_0.5
    assert terms["net"] == pytest.approx(10.0) and tr.net == terms["net"]


def test_coverage_fitness_rises_to_half_at_x05_and_ninety_percent_at_x09():
    tr = _robot(TABLE12, terms="coverage")
    assert _tick(tr, 0.0, coverage=0.15)["coverage"] == pytest.approx(2.5)  # x⁺_0.5 = 0.15
    x09 = x_at_fraction(0.9, rate_for_half(0.15))
    assert _tick(tr, 1.0, coverage=x09)["coverage"] == pytest.approx(4.5)
    assert _tick(tr, 2.0, coverage=0.0)["coverage"] == 0.0


def test_failure_terms_decay_with_their_half_lives():
    # Table 6: F_cff 50 halving every 500 s, F_oaf 50 every 100 s; Table 12: 10 and 0.01 / 0.5 s
    for params, (t_cff, t_oaf) in ((TABLE6, (500.0, 100.0)), (TABLE12, (0.01, 0.5))):
        tr = _robot(params)
        _tick(tr, 0.0)
        _tick(tr, 10.0, contact=True)  # an avoidance failure at 10 s
        tr.communication_failure(10.0)
        at = _tick(tr, 10.0, contact=True)
        assert (at["cff"], at["oaf"]) == (
            params.communication_failure.F1,
            params.avoidance_failure.F1,
        )
        later = _tick(tr, 10.0 + t_oaf)
        assert later["oaf"] == pytest.approx(params.avoidance_failure.F1 / 2)
        later = _tick(tr, 10.0 + 2 * t_cff)
        assert later["cff"] == pytest.approx(params.communication_failure.F1 / 4)
        assert later["failure"] == later["cff"] + later["oaf"]


def test_communication_failure_makes_net_fitness_negative_then_recovers():
    # §6.5.3.1: success ≈ 21.5 and F_cff = 50 gives about -28.5 at the failure; the robot is
    # out of allocation until 50·2^(-(t - t0)/500) falls below F_success.
    tr = _robot(TABLE6)
    _tick(tr, 0.0, 0.6)
    t0 = 1105.0
    recovered = success = None
    for t in range(1, 4000):
        if t % 100 == 0:
            tr.target_reached(float(t))  # keeps x = 0.01/s: F_trf = 10
        if t == t0:
            tr.communication_failure(t0)
        terms = _tick(tr, float(t), 0.6)
        if t == t0:
            assert terms["cff"] == pytest.approx(50.0)
            assert terms["net"] == pytest.approx(terms["success"] - 50.0)
            assert terms["net"] < 0.0
        if t > t0 and recovered is None and tr.net >= 0.0:
            recovered, success = float(t), terms["success"]
    assert success == pytest.approx(10.0 + 5.0 * (1 - 2 ** (-0.6 / 0.15)), abs=0.2)
    # F_trf saw-tooths between targets (N/t), hence the tolerance
    assert recovered == pytest.approx(t0 + 500.0 * math.log2(50.0 / success), abs=20.0)


def test_obstacle_encounter_without_contact_is_a_success_and_contact_a_failure():
    tr = _robot(TABLE6, clear_time=1.0)
    t = 0.0
    for sensed, contact in [(True, False)] * 5 + [(False, False)] * 15:  # one clean encounter
        _tick(tr, t, sensed=sensed, contact=contact)
        t += 0.1
    assert (tr.avoided, tr.avoidance_failures) == (1, 0)
    for sensed, contact in [(True, False)] * 3 + [(True, True)] * 3 + [(False, False)] * 15:
        _tick(tr, t, sensed=sensed, contact=contact)
        t += 0.1
    assert (tr.avoided, tr.avoidance_failures) == (1, 1)  # one contact onset, encounter not counted
    oaf = _tick(tr, t)["oaf"]
    assert oaf == pytest.approx(50.0 * 2 ** (-(t - 0.1 - 2.3) / 100.0), rel=0.02)
    assert tr.last_avoidance_failure == pytest.approx(2.3)


def test_avoidance_success_frequency_of_one_per_5_s_gives_half_fitness():
    # Table 6: F_oas = 5 at x⁺_0.5 = 0.2/s
    tr = _robot(TABLE6, terms="all")
    t = 0.0
    for _ in range(10):  # ten clean encounters of 5 s each (seen for 1 s, clear for 4 s)
        for k in range(50):
            _tick(tr, t, sensed=k < 10)
            t += 0.1
    assert tr.avoided == 10
    assert _tick(tr, 50.0)["oas"] == pytest.approx(2.5)


@pytest.mark.parametrize(
    "terms,nonzero",
    [
        ("coverage", {"coverage"}),
        ("target_reaching", {"trf"}),
        ("distance", set()),
        ("all", {"trf", "coverage", "cff"}),
    ],
)
def test_ablations_enable_only_the_selected_fitness_terms(terms, nonzero):
    tr = _robot(TABLE6, terms=terms)
    _tick(tr, 0.0)
    tr.target_reached(50.0)
    tr.communication_failure(90.0)
    v = _tick(tr, 100.0, coverage=0.2)
    assert {k for k in ("trf", "oas", "coverage", "cff", "oaf") if v[k] != 0.0} == nonzero
    assert (tr.distance(25.0) != 0.0) == (terms in ("all", "distance"))
    assert v["net"] == v["success"] - v["failure"]


def test_distance_fitness_halves_at_25_m():
    assert _robot(TABLE6).distance(25.0) == pytest.approx(2.5)  # Table 6: F_d 5, x⁺_0.5 = 25 m
    assert _robot(TABLE6).distance(0.0) == 0.0


def test_net_is_nan_and_terms_empty_before_the_first_update():
    tr = _robot(TABLE6)
    assert math.isnan(tr.net) and tr.terms == {} and tr.start is None
    _tick(tr, 3.0)
    assert tr.start == 3.0 and list(tr.terms) == list(VALUES)


def test_terms_dict_is_kept_while_the_values_are_unchanged():
    tr = _robot(TABLE6)
    first = _tick(tr, 1.0, 0.3)
    assert _tick(tr, 2.0, 0.3) is first  # nothing happened: rates 0, same coverage
    second = _tick(tr, 3.0, 0.4)
    assert second is not first and second["coverage"] > first["coverage"]
    tr.target_reached(3.5)
    assert _tick(tr, 4.0, 0.4)["trf"] > 0.0  # a target since: the rate (and F_trf) rose


def test_each_robot_of_a_swarm_has_the_fitness_of_its_own_events():
    # three robots in one pass: a robot's terms follow from its own events alone
    swarm = SwarmFitness(TABLE6, 3)
    rows = np.arange(3)
    swarm.update(rows, np.array([0.0, 5.0, 0.0]), np.zeros(3, bool), np.zeros(3, bool), np.zeros(3))
    swarm.row(0).target_reached(10.0)
    swarm.row(2).communication_failure(20.0)
    t = np.array([100.0, 105.0, 100.0])  # robot 1's clock runs 5 s ahead
    swarm.update(rows, t, np.zeros(3, bool), np.array([False, True, False]), np.full(3, 0.15))
    r0, r1, r2 = (swarm.row(i).terms for i in rows)
    assert r0["trf"] == pytest.approx(20.0 * (1 - 2 ** (-0.01 / 0.01)))  # 1 target in 100 s
    assert r1["trf"] == r2["trf"] == 0.0
    assert r1["oaf"] == 50.0 and r0["oaf"] == r2["oaf"] == 0.0  # robot 1 touched at 105 s
    assert r2["cff"] == pytest.approx(50.0 * 2 ** (-80.0 / 500.0)) and r0["cff"] == 0.0
    assert r0["coverage"] == r1["coverage"] == r2["coverage"] == pytest.approx(2.5)
    assert swarm.values[:, -1].tolist() == [r0["net"], r1["net"], r2["net"]]
    # a pass over some rows leaves the others as they were
    swarm.update(np.array([1]), np.array([106.0]), np.ones(1, bool), np.ones(1, bool), np.ones(1))
    assert swarm.row(0).terms is r0 and swarm.row(2).terms is r2
    assert swarm.row(1).avoidance_failures == 1  # still touching: no new onset
