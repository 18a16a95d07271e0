"""Eq. (1) force law and the Table 1 parameter sets (thesis §3.2.2.10)."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest

from controllers.fields import (
    FieldParams,
    force_magnitude,
    ordered,
    point_distances,
    summed_forces,
    table1,
    with_overrides,
)

TABLE1 = table1(psr=10.0, odsr=10.0, rsdsr=5.0, cr=50.0)


def field_on(
    origin: np.ndarray, points: np.ndarray, p: FieldParams, attract: bool
) -> tuple[np.ndarray, np.ndarray, bool]:
    """One robot at ``origin`` (3,) in the field of ``points`` (k > 0, 3) m, towards them if
    ``attract`` (:func:`summed_forces` of one robot): its force (3,), the distances (k,) m
    and whether it feels the field."""
    diff = points - origin if attract else origin - points
    dist = point_distances(diff)
    force, felt, _ = summed_forces((0,), diff, dist, p)
    return force[0], dist, bool(felt[0])


FINITE = [name for name, p in TABLE1.items() if math.isfinite(p.x3)]


@pytest.mark.parametrize("name", FINITE)
def test_force_law_takes_table1_values_at_region_boundaries(name):
    p = TABLE1[name]
    eps = 1e-9
    assert force_magnitude(0.0, p) == pytest.approx(p.f1)
    assert force_magnitude(p.x1 - eps, p) == pytest.approx(p.f1)
    assert force_magnitude(p.x1, p) == pytest.approx(p.f1, abs=1e-6)  # R2 starts at F1
    assert force_magnitude(p.x2 - eps, p) == pytest.approx(p.f2, abs=1e-6)  # R2 ends at F2
    assert force_magnitude(p.x2, p) == pytest.approx(p.f2, abs=1e-6)  # R3 starts at F2
    assert force_magnitude(p.x3 - eps, p) == pytest.approx(p.f3, abs=1e-6)  # R3 ends at F3
    assert force_magnitude(p.x3, p) == pytest.approx(p.f3)
    assert force_magnitude(1e6, p) == pytest.approx(p.f3)


@pytest.mark.parametrize("name", FINITE)
def test_force_law_is_continuous_and_non_increasing(name):
    p = TABLE1[name]
    x = np.linspace(0.0, p.x3 + 2.0, 20001)
    f = force_magnitude(x, p)
    step = np.abs(np.diff(f))
    assert np.all(np.diff(f) <= 1e-9)
    # continuous: no step is much larger than both its neighbours (a jump would stand alone)
    neighbours = np.maximum(np.r_[step[1:], 0.0], np.r_[0.0, step[:-1]])
    assert np.all(step <= 3.0 * neighbours + 1e-6)


def test_quadratic_region_is_m_over_x_squared_plus_n():
    p = TABLE1["target_reaching"]  # F1 50, F2 20, x1 2, x2 7.5
    m = (p.f1 - p.f2) * p.x1**2 * p.x2**2 / (p.x2**2 - p.x1**2)
    n = p.f1 - (p.f1 - p.f2) * p.x2**2 / (p.x2**2 - p.x1**2)
    x = np.array([2.5, 4.0, 6.0, 7.0])
    np.testing.assert_allclose(force_magnitude(x, p), m / x**2 + n)
    # R3 is the straight line from (x2, F2) to (x3, F3): its midpoint
    assert force_magnitude((p.x2 + p.x3) / 2, p) == pytest.approx((p.f2 + p.f3) / 2)


def test_table1_values_for_given_sensor_ranges():
    t = table1(psr=10.0, odsr=5.0, rsdsr=5.0, cr=50.0)
    tr = t["target_reaching"]
    assert (tr.f1, tr.f2, tr.f3, tr.x1, tr.x2, tr.x3) == (50.0, 20.0, 20.0, 2.0, 7.5, 8.0)
    # a target detected anywhere up to PSR = 10 m draws the robot (§6.3), weakest beyond x2
    assert force_magnitude(9.9, tr) == 20.0 and force_magnitude(7.0, tr) > 20.0
    rep = t["obstacle_repulsive"]
    assert (rep.f1, rep.f2, rep.x1, rep.x2, rep.x3) == (100.0, 5.0, 1.0, 3.5, 4.0)
    sep = t["robot_separation"]
    assert (sep.f1, sep.f2, sep.f3, sep.x2, sep.x3) == (40.0, 11.0, 10.0, 2.5, 3.0)
    assert t["communication"].x2 == 47.5 and t["communication"].x3 == 48.0
    # an acknowledged worker up to CR + PSR + spread from its subtask is still drawn to it
    assert force_magnitude(60.0, t["communication"]) == 20.0
    em = t["environment_monitor"]
    assert (em.f1, em.f2, em.x1, em.x2, em.x3) == (40.0, 2.0, 2.0, 3.8, 4.0)
    # ODSR = 5 makes the tangential R2 empty (x2 = ODSR/2 − 1.5 = 1 = x1): F1 then the R3 ramp
    tan = t["obstacle_tangential"]
    assert tan.x1 == tan.x2 == 1.0 and tan.x3 == 1.5
    assert force_magnitude(0.99, tan) == 10.0
    assert force_magnitude(1.25, tan) == pytest.approx(0.5)


def test_crossed_bounds_for_short_ranges_are_ordered():
    t = table1(psr=3.0, odsr=2.0, rsdsr=1.0, cr=0.0)
    for p in t.values():
        assert p.x1 <= p.x2 <= p.x3
    assert force_magnitude(1.9, t["target_reaching"]) == 50.0
    assert force_magnitude(2.1, t["target_reaching"]) == 20.0  # R1, then F3 = F2
    assert force_magnitude(1.1, t["obstacle_repulsive"]) == 0.0  # R1, then F3 = 0


def test_wander_fields_are_constant_at_every_distance():
    for name in ("heuristic_wander", "adaptive_wander"):
        np.testing.assert_array_equal(
            force_magnitude(np.array([0.0, 1.0, 1e3, 1e9]), TABLE1[name]), 40.0
        )


def test_overrides_replace_only_the_given_values():
    ov = SimpleNamespace(
        behavior="target_reaching", f1=None, f2=None, f3=0.0, x1=None, x2=None, x3=None
    )  # Table 1 as printed
    out = with_overrides(TABLE1, [ov])
    tr = out["target_reaching"]
    assert (tr.f1, tr.f2, tr.f3, tr.x3) == (50.0, 20.0, 0.0, TABLE1["target_reaching"].x3)
    assert force_magnitude(9.0, tr) == 0.0  # nothing beyond x3
    assert out["communication"] is TABLE1["communication"]
    bad = SimpleNamespace(
        behavior="target_reaching", f1=None, f2=None, f3=None, x1=None, x2=1.0, x3=None
    )
    with pytest.raises(ValueError, match="x1 <= x2 <= x3"):
        with_overrides(TABLE1, [bad])


def test_particle_forces_add_up_and_symmetric_particles_cancel_sideways():
    p = FieldParams(100.0, 5.0, 0.0, 1.0, 3.5, 4.0)
    origin = np.zeros(3)
    pts = np.array([[2.0, 1.0, 0.0], [2.0, -1.0, 0.0]])
    force, dist, _ = field_on(origin, pts, p, attract=False)
    np.testing.assert_allclose(dist, math.sqrt(5.0))
    one = force_magnitude(math.sqrt(5.0), p)
    np.testing.assert_allclose(force, [-2 * one * 2 / math.sqrt(5.0), 0.0, 0.0], atol=1e-12)
    pull, _, _ = field_on(origin, pts[:1], p, attract=True)
    assert pull[0] > 0 and pull[1] > 0


def _probe_distances(p: FieldParams) -> list[float]:
    """0, the region bounds and their float neighbours, and points inside every region."""
    xs = [0.0, 1e-12, 0.5, 2.0, 5.0, 1e6, math.inf, math.nan]
    for b in (p.x1, p.x2, p.x3):
        if math.isfinite(b):
            xs += [math.nextafter(b, -math.inf), b, math.nextafter(b, math.inf)]
    if math.isfinite(p.x3):
        xs += np.linspace(0.0, p.x3 + 1.0, 57).tolist()
    return xs


CASES = list(TABLE1.values()) + [
    FieldParams(40.0, 3.0, 1.0, 2.0, math.inf, math.inf),  # R2 reaches to infinity
    FieldParams(40.0, 3.0, 1.0, 2.0, 5.0, math.inf),  # R3 reaches to infinity
    FieldParams(40.0, 3.0, 1.0, 2.0, 2.0, 7.0),  # empty R2
    FieldParams(40.0, 3.0, 1.0, 2.0, 2.0, 2.0),  # R1 then straight to F3
]


@pytest.mark.parametrize("p", CASES, ids=repr)
def test_one_distance_and_arrays_of_any_length_give_the_same_magnitudes(p):
    xs = _probe_distances(p)
    one = [p.at(x) for x in xs]
    assert all(type(v) is float for v in one)
    many = np.array(xs * 5)  # longer than the point-by-point limit: the numpy path
    assert len(many) > 32
    short = force_magnitude(np.array(xs[:8]), p)
    for got in (force_magnitude(many, p)[: len(xs)], np.array([force_magnitude(x, p) for x in xs])):
        np.testing.assert_array_equal(got, one)
    np.testing.assert_array_equal(short, one[:8])
    assert p.magnitude(xs[3]) == one[3] and isinstance(p.magnitude(xs[3]), float)
    assert force_magnitude(np.zeros((0, 3)), p).shape == (0, 3)


def test_force_law_at_the_region_bounds_follows_the_half_open_regions():
    p = ordered(50.0, 20.0, 0.0, 2.0, 7.5, 8.0)  # F1 50 on [0, 2), R2 [2, 7.5), R3 [7.5, 8), F3 0
    assert p.at(math.nextafter(2.0, 0.0)) == 50.0
    assert p.at(2.0) == pytest.approx(50.0) and p.at(7.5) == pytest.approx(20.0)
    assert p.at(math.nextafter(8.0, 0.0)) > 0.0 and p.at(8.0) == 0.0
    assert p.at(math.inf) == 0.0 and p.at(math.nan) == 0.0  # no region: F3
    assert (
        TABLE1["heuristic_wander"].at(1e300) == 40.0
        and TABLE1["heuristic_wander"].at(math.inf) == 0.0
    )


def test_a_field_says_whether_any_point_is_felt():
    p = TABLE1["obstacle_repulsive"]  # zero beyond x3 = 9 m (ODSR 10)
    far = np.array([[20.0, 0.0, 0.0], [0.0, -15.0, 0.0]])
    force, dist, felt = field_on(np.zeros(3), far, p, attract=False)
    assert not felt and not np.any(force)
    np.testing.assert_allclose(dist, [20.0, 15.0])
    force, _, felt = field_on(np.zeros(3), np.vstack([far, [[0.0, 3.0, 0.0]]]), p, False)
    assert felt and force[1] == pytest.approx(-p.at(3.0))


def test_point_at_the_robot_position_adds_no_force_and_long_point_sets_sum_alike():
    p = FieldParams(100.0, 5.0, 0.0, 1.0, 3.5, 4.0)
    rng = np.random.default_rng(0)
    pts = rng.uniform(-4.0, 4.0, size=(40, 3))
    pts[0] = 0.0  # at the robot
    for k in (3, 40):  # point by point and the numpy path
        force, dist, _ = field_on(np.zeros(3), pts[:k], p, attract=False)
        rows = [-q / d * p.at(d) for q, d in zip(pts[1:k], dist[1:], strict=True)]
        np.testing.assert_allclose(force, np.sum(rows, axis=0), rtol=1e-12, atol=1e-12)
        assert dist[0] == 0.0
