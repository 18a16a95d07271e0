"""Fitness functions of thesis §4.2.2.7 and their presets (Tables 6, 12)."""

import math

import pytest

from controllers.planner.fitness import (
    TABLE6,
    TABLE12,
    FailureParams,
    FitnessTracker,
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


def test_target_reaching_frequency_of_one_per_100_s_gives_half_fitness():
    tr = FitnessTracker(TABLE12)
    tr.observe(0.0, False, False)
    for k in range(1, 6):
        tr.target_reached(100.0 * k)
    terms = tr.terms(500.0, coverage=0.0)
    assert terms.trf == pytest.approx(10.0)  # x = 5 / 500 s = x⁺_0.5
    assert terms.net == pytest.approx(10.0)


def test_communication_failure_makes_net_fitness_negative_then_recovers():
    # §6.5.3.1: success ≈ 21.5 and F_cff = 50 gives about -28.5 at the failure; the robot is
    # out of allocation until 50·2^(-(t - t0)/500) falls below F_success.
    tr = FitnessTracker(TABLE6)
    tr.observe(0.0, False, False)
    t0 = 1105.0
    recovered = success = None
    for t in range(1, 4000):
        if t % 100 == 0:
            tr.target_reached(float(t))  # keeps x = 0.01/s: F_trf = 10
        if t == t0:
            tr.communication_failure(t0)
            at_failure = tr.terms(t0, coverage=0.6)
            assert at_failure.cff == pytest.approx(50.0)
            assert at_failure.net == pytest.approx(at_failure.success - 50.0)
            assert at_failure.net < 0.0
        if t > t0 and recovered is None and tr.terms(float(t), 0.6).net >= 0.0:
            recovered, success = float(t), tr.terms(float(t), 0.6).success
    assert success == pytest.approx(10.0 + 5.0 * (1 - 2 ** (-0.6 / 0.15)), abs=0.2)
    # F_trf saw-tooths between targets (N/t), hence the tolerance
    assert recovered == pytest.approx(t0 + 500.0 * math.log2(50.0 / success), abs=20.0)


def test_obstacle_encounter_without_contact_is_a_success_and_contact_a_failure():
    tr = FitnessTracker(TABLE6, clear_time=1.0)
    t = 0.0
    for sensed, contact in [(True, False)] * 5 + [(False, False)] * 15:  # one clean encounter
        tr.observe(t, sensed, contact)
        t += 0.1
    assert (tr.avoided, tr.avoidance_failures) == (1, 0)
    for sensed, contact in [(True, False)] * 3 + [(True, True)] * 3 + [(False, False)] * 15:
        tr.observe(t, sensed, contact)
        t += 0.1
    assert (tr.avoided, tr.avoidance_failures) == (1, 1)  # one contact onset, encounter not counted
    assert tr.terms(t, 0.0).oaf == pytest.approx(50.0 * 2 ** (-(t - 0.1 - 2.3) / 100.0), rel=0.02)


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
    tr = FitnessTracker(TABLE6, terms=terms)
    tr.observe(0.0, False, False)
    tr.target_reached(50.0)
    tr.communication_failure(90.0)
    v = tr.terms(100.0, coverage=0.2).as_dict()
    assert {k for k in ("trf", "oas", "coverage", "cff", "oaf") if v[k] != 0.0} == nonzero
    assert (tr.distance(25.0) != 0.0) == (terms in ("all", "distance"))
    assert tr.total(100.0, 0.2, 25.0) == pytest.approx(v["net"] - tr.distance(25.0))


def _terms_from_scratch(tr: FitnessTracker, t: float, coverage: float) -> tuple[float, ...]:
    """The five terms evaluated directly from the parameters (no reuse)."""
    p = tr.params
    elapsed = t - tr.start
    return (
        p.target_reaching(tr.targets_reached / elapsed if elapsed > 0 else 0.0),
        p.avoidance_success(tr.avoided / elapsed if elapsed > 0 else 0.0),
        p.coverage(coverage),
        p.communication_failure(t, tr.last_communication_failure),
        p.avoidance_failure(t, tr.last_avoidance_failure),
    )


def test_terms_are_reused_only_while_their_inputs_are_unchanged():
    tr = FitnessTracker(TABLE6)
    tr.observe(0.0, False, False)
    first = tr.terms(1.0, 0.3)
    assert tr.terms(2.0, 0.3) is first  # nothing happened yet: rates 0, same coverage
    assert tr.terms(3.0, 0.4) is not first  # coverage changed
    steps = [
        (4.0, 0.4, None),
        (5.0, 0.4, "target"),
        (6.0, 0.4, None),
        (7.0, 0.5, "comm"),
        (7.0, 0.5, "comm"),  # a failure at the time of the last evaluation
        (8.0, 0.5, None),
        (8.0, 0.5, None),
    ]
    for t, coverage, event in steps:
        if event == "target":
            tr.target_reached(t)
        elif event == "comm":
            tr.communication_failure(t)
        terms = tr.terms(t, coverage)
        got = (terms.trf, terms.oas, terms.coverage, terms.cff, terms.oaf)
        assert got == _terms_from_scratch(tr, t, coverage)
        assert terms.as_dict()["net"] == terms.net == terms.success - terms.failure
