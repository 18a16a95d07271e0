"""The validation statistics: each row of ``experiments.validation_table`` evaluated on the
finished runs of one backend, and MuJoCo compared with kinematic.

An :class:`Estimate` is the mean of a sample's finite values with its 95 % confidence interval
(Student's t over seeds, ``scipy.stats.t.interval``; none below 2 values); ``n`` counts the
finite values, ``runs`` the finished runs the sample matched (a NaN value, e.g. 95 % coverage
never reached, is a run without a value). A row's verdict is ``PASS`` or ``FAIL``, or ``n/a``
where the runs do not hold what it needs (no matching run, or an axis swept at fewer than two
values at this scale); ``why`` says what decided it.

MuJoCo against kinematic (the validation backend): for a value or ratio row the difference of
the means with its 95 % Welch interval (``scipy.stats.ttest_ind(equal_var=False)``);
``differs`` when that interval excludes 0. For an ordering or curve row ``differs`` when the two
backends' verdicts differ.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy import stats

from experiments.validation_rows import (
    CurveRow,
    OrderRow,
    RatioRow,
    Row,
    Sample,
    ValueRow,
)

__all__ = ["Estimate", "Outcome", "Comparison", "estimate", "evaluate", "compare", "sample_values"]

LEVEL = 0.95
PASS, FAIL, NA = "PASS", "FAIL", "n/a"

Rows = Sequence[dict[str, Any]]
# study name → one backend's results rows (results_file.ResultsFile.typed)
Data = Mapping[str, Rows]


@dataclass(frozen=True)
class Estimate:
    """Mean and 95 % CI (``low``, ``high``; None below 2 values) of ``n`` finite values out of
    ``runs`` finished runs."""

    mean: float | None
    low: float | None
    high: float | None
    n: int
    runs: int


def estimate(values: Sequence[float], runs: int | None = None) -> Estimate:
    """The :class:`Estimate` of ``values`` (NaN dropped); ``runs`` defaults to ``len(values)``."""
    v = np.asarray([x for x in values if math.isfinite(x)], dtype=float)
    runs = len(values) if runs is None else runs
    if len(v) == 0:
        return Estimate(None, None, None, 0, runs)
    mean = float(np.mean(v))
    if len(v) < 2:
        return Estimate(mean, None, None, 1, runs)
    sem = float(stats.sem(v))
    if sem == 0.0:
        return Estimate(mean, mean, mean, len(v), runs)
    low, high = stats.t.interval(LEVEL, len(v) - 1, loc=mean, scale=sem)
    return Estimate(mean, float(low), float(high), len(v), runs)


def _matching(sample: Sample, data: Data) -> list[dict[str, Any]]:
    return [
        r
        for r in data.get(sample.study, ())
        if r["status"] == "ok" and all(r.get(k) == v for k, v in sample.where.items())
    ]


def sample_values(sample: Sample, data: Data) -> list[float]:
    """The sample's metric in every finished matching run, in (point, seed) order."""
    return [float(r[sample.metric]) for r in _matching(sample, data)]


def ratio_values(num: Sample, den: Sample, data: Data) -> list[float]:
    """Per seed: ``num``'s value / ``den``'s value (runs paired by seed; NaN where either is
    missing or the denominator is 0)."""
    a = {r["seed"]: float(r[num.metric]) for r in _matching(num, data)}
    b = {r["seed"]: float(r[den.metric]) for r in _matching(den, data)}
    return [
        a[s] / b[s] if math.isfinite(a[s]) and math.isfinite(b[s]) and b[s] != 0.0 else math.nan
        for s in sorted(set(a) & set(b))
    ]


@dataclass(frozen=True)
class Outcome:
    """One row on one backend: the verdict, why, the row's number (``value``: the sample, the
    ratio, or for an argmin the estimate at ``x``), and every term it read (label, estimate)."""

    verdict: str
    why: str
    value: Estimate | None
    terms: tuple[tuple[str, Estimate], ...] = ()
    x: float | None = None


def _g(x: float | None) -> str:
    return "–" if x is None else f"{x:.4g}"


def _check_value(est: Estimate, row: ValueRow | RatioRow) -> Outcome:
    if est.runs == 0:
        return Outcome(NA, "no finished run", est)
    if est.mean is None:
        return Outcome(FAIL, f"no value in {est.runs} runs", est)
    ok = row.tolerance.holds(est.mean)
    return Outcome(
        PASS if ok else FAIL,
        f"{_g(est.mean)} {'inside' if ok else 'outside'} {row.tolerance.text}",
        est,
    )


def _check_order(row: OrderRow, data: Data) -> Outcome:
    terms = tuple((s.label, estimate(sample_values(s, data))) for s in row.samples)
    ests = [e for _, e in terms]
    if all(e.runs == 0 for e in ests):
        return Outcome(NA, "no finished run", None, terms)
    for label, e in terms:
        if e.mean is None:
            return Outcome(FAIL, f"no value for {label}", None, terms)
    for (la, a), (lb, b) in zip(terms, terms[1:], strict=False):
        if not a.mean < b.mean:  # type: ignore[operator]
            return Outcome(FAIL, f"{la} {_g(a.mean)} ≥ {lb} {_g(b.mean)}", None, terms)
    for i in range(len(terms)):
        for j in range(i + 1, len(terms)):
            ti, tj = row.thesis[i], row.thesis[j]
            if ti is None or tj is None or ti <= 0 or tj / ti < row.ci_gap:
                continue
            (la, a), (lb, b) = terms[i], terms[j]
            if a.high is None or b.low is None:
                return Outcome(FAIL, f"n < 2: no CI for {la} vs {lb}", None, terms)
            if not a.high < b.low:
                return Outcome(
                    FAIL,
                    f"CIs overlap: {la} ≤ {_g(a.high)}, {lb} ≥ {_g(b.low)} (thesis ×{tj / ti:.2g})",
                    None,
                    terms,
                )
    return Outcome(PASS, "means rise in order, CI gaps hold", None, terms)


def _curve_terms(row: CurveRow, data: Data) -> list[tuple[Any, Estimate]]:
    by_x: dict[Any, list[float]] = {}
    for r in _matching(row.sample, data):
        by_x.setdefault(r[row.axis], []).append(float(r[row.sample.metric]))
    return [(x, estimate(by_x[x])) for x in sorted(by_x)]


def _check_curve(row: CurveRow, data: Data) -> Outcome:
    points = _curve_terms(row, data)
    terms = tuple((f"{row.axis}={x:g}", e) for x, e in points)
    if len(points) < 2:
        return Outcome(NA, f"{len(points)} value(s) of {row.axis} at this scale", None, terms)
    have = [(x, e) for x, e in points if e.mean is not None]
    if row.check == "argmin":
        if not have:
            return Outcome(FAIL, "no value at any point", None, terms)
        x, e = min(have, key=lambda p: p[1].mean)  # type: ignore[arg-type, return-value]
        assert row.tolerance is not None
        ok = row.tolerance.holds(float(x))
        why = (
            f"smallest at {row.axis} = {x:g}, {'inside' if ok else 'outside'} {row.tolerance.text}"
        )
        return Outcome(PASS if ok else FAIL, why, e, terms, float(x))
    (x0, first), (x1, last) = points[0], points[-1]
    if first.mean is None or last.mean is None:
        return Outcome(
            FAIL, f"no value at {row.axis} = {x0 if first.mean is None else x1:g}", None, terms
        )
    ok = last.mean < first.mean if row.check == "falls" else last.mean > first.mean
    rel = "<" if last.mean < first.mean else "≥"
    why = f"{_g(last.mean)} at {x1:g} {rel} {_g(first.mean)} at {x0:g}"
    return Outcome(PASS if ok else FAIL, why, None, terms)


def row_values(row: ValueRow | RatioRow, data: Data) -> list[float]:
    """The per-run values of a value row, or the per-seed ratios of a ratio row."""
    if isinstance(row, RatioRow):
        return ratio_values(row.num, row.den, data)
    return sample_values(row.sample, data)


def evaluate(row: Row, data: Data) -> Outcome:
    """``row`` on one backend's finished runs (``data``: study → results rows)."""
    if isinstance(row, ValueRow | RatioRow):
        return _check_value(estimate(row_values(row, data)), row)
    if isinstance(row, OrderRow):
        return _check_order(row, data)
    return _check_curve(row, data)


@dataclass(frozen=True)
class Comparison:
    """MuJoCo − kinematic for one row: the difference of means and its 95 % Welch interval
    (value and ratio rows), and whether the two differ (None: not decidable)."""

    diff: float | None
    low: float | None
    high: float | None
    differs: bool | None


def welch_interval(a: Sequence[float], b: Sequence[float]) -> tuple[float, float] | None:
    """95 % CI of mean(a) − mean(b) (Welch), finite values only; None below 2 values each."""
    x = np.asarray([v for v in a if math.isfinite(v)], dtype=float)
    y = np.asarray([v for v in b if math.isfinite(v)], dtype=float)
    if len(x) < 2 or len(y) < 2:
        return None
    d = float(x.mean() - y.mean())
    if np.var(x) == 0.0 and np.var(y) == 0.0:
        return d, d
    ci = stats.ttest_ind(x, y, equal_var=False).confidence_interval(LEVEL)
    return float(ci.low), float(ci.high)


def compare(row: Row, mujoco: Data, kinematic: Data, mj: Outcome, kin: Outcome) -> Comparison:
    """MuJoCo against kinematic for ``row`` (its outcomes on each backend given)."""
    if isinstance(row, ValueRow | RatioRow):
        a, b = row_values(row, mujoco), row_values(row, kinematic)
        if mj.value is None or kin.value is None or mj.value.mean is None or kin.value.mean is None:
            return Comparison(None, None, None, None)
        diff = mj.value.mean - kin.value.mean
        ci = welch_interval(a, b)
        if ci is None:
            return Comparison(diff, None, None, None)
        return Comparison(diff, ci[0], ci[1], not ci[0] <= 0.0 <= ci[1])
    if NA in (mj.verdict, kin.verdict):
        return Comparison(None, None, None, None)
    return Comparison(None, None, None, mj.verdict != kin.verdict)
