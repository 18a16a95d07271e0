"""The kinds of row of the validation table (``experiments.validation_table``) and their
tolerances.

A row's sample is a :class:`Sample`: one metric of one registered study (a column of its
results.csv), over the finished runs whose columns equal ``where``. Four kinds of row:

- :class:`ValueRow`: the sample's mean lies inside a :class:`Tolerance` (e.g. ``≤ 0.035``).
- :class:`RatioRow`: the mean of the per-seed ratio of two samples of the same study, paired by
  seed (the runner's common random numbers), lies inside the tolerance.
- :class:`OrderRow`: the samples' means rise strictly in the order given; for every pair whose
  thesis values differ by a factor of ``ci_gap`` or more, the two 95 % CIs do not overlap.
- :class:`CurveRow`: over the values of one swept ``axis``: where the smallest mean lies
  (``argmin``, its axis value inside the tolerance), or whether the mean at the last axis value
  is below (``falls``) or above (``rises``) the mean at the first.

A tolerance's ``source`` is issue 17's "Done means" (``ISSUE``) or ``CHOSEN`` here, and why.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

__all__ = [
    "Sample",
    "Tolerance",
    "ValueRow",
    "RatioRow",
    "OrderRow",
    "CurveRow",
    "Row",
    "at_most",
    "at_least",
    "between",
    "within",
    "relative",
    "samples",
    "thesis_text",
    "source_text",
    "tolerance_text",
]

ISSUE = "issue 17, Done means"
CHOSEN = "chosen"


@dataclass(frozen=True)
class Sample:
    """One metric of one study over the finished runs matching ``where`` (column → value);
    ``label`` names it in orderings."""

    study: str
    metric: str
    where: Mapping[str, Any] = field(default_factory=dict)
    label: str = ""


@dataclass(frozen=True)
class Tolerance:
    """A closed interval [``low``, ``high``] (None: unbounded) and how to read it: ``text``
    (e.g. ``"≤ 0.035"``) and ``source`` (issue 17's Done means, or chosen here and why)."""

    low: float | None
    high: float | None
    text: str
    source: str

    def holds(self, x: float) -> bool:
        """Whether ``x`` lies inside the interval (never for NaN)."""
        if not math.isfinite(x):
            return False
        return (self.low is None or x >= self.low) and (self.high is None or x <= self.high)


def at_most(x: float, source: str = ISSUE) -> Tolerance:
    return Tolerance(None, x, f"≤ {x:g}", source)


def at_least(x: float, source: str = ISSUE) -> Tolerance:
    return Tolerance(x, None, f"≥ {x:g}", source)


def between(lo: float, hi: float, source: str = ISSUE) -> Tolerance:
    return Tolerance(lo, hi, f"[{lo:g}, {hi:g}]", source)


def within(thesis: float, d: float, what: str, source: str = ISSUE) -> Tolerance:
    """``thesis ± d``; ``what`` names d (e.g. ``"1 thesis σ"``)."""
    return Tolerance(thesis - d, thesis + d, f"{thesis:g} ± {d:.3g} ({what})", source)


def relative(thesis: float, frac: float) -> Tolerance:
    """``thesis ± frac·|thesis|``, a tolerance chosen here where the thesis gives no spread."""
    why = f"{CHOSEN}: ±{100 * frac:g} %, the thesis gives no spread"
    return within(thesis, abs(thesis) * frac, f"±{100 * frac:g} %", why)


@dataclass(frozen=True)
class ValueRow:
    id: str
    section: str
    quantity: str
    sample: Sample
    thesis: float | None
    tolerance: Tolerance
    unit: str = ""


@dataclass(frozen=True)
class RatioRow:
    id: str
    section: str
    quantity: str
    num: Sample
    den: Sample
    thesis: float | None
    tolerance: Tolerance
    unit: str = ""


@dataclass(frozen=True)
class OrderRow:
    """``samples`` in the order in which the means must rise; ``thesis`` their thesis values."""

    id: str
    section: str
    quantity: str
    samples: tuple[Sample, ...]
    thesis: tuple[float | None, ...]
    ci_gap: float = 1.5
    source: str = ISSUE


@dataclass(frozen=True)
class CurveRow:
    """``check`` is ``argmin`` (tolerance: the axis values allowed), ``falls`` or ``rises``."""

    id: str
    section: str
    quantity: str
    sample: Sample
    axis: str
    check: str
    thesis: str
    tolerance: Tolerance | None = None
    unit: str = ""


Row = ValueRow | RatioRow | OrderRow | CurveRow


def samples(row: Row) -> tuple[Sample, ...]:
    """Every sample a row reads."""
    if isinstance(row, RatioRow):
        return (row.num, row.den)
    if isinstance(row, OrderRow):
        return row.samples
    return (row.sample,)


def thesis_text(row: Row) -> str:
    """The thesis's value of a row as table text."""
    if isinstance(row, CurveRow):
        return row.thesis
    if isinstance(row, OrderRow):
        return " < ".join(
            f"{s.label} {t:g}" if t is not None else s.label
            for s, t in zip(row.samples, row.thesis, strict=True)
        )
    return "–" if row.thesis is None else f"{row.thesis:g}"


def source_text(row: Row) -> str:
    """Where a row's tolerance comes from: issue 17's Done means, or chosen here (and why)."""
    if isinstance(row, OrderRow):
        return row.source
    if isinstance(row, CurveRow) and row.tolerance is None:
        return f"{CHOSEN}: the thesis's trend"
    assert row.tolerance is not None
    return row.tolerance.source


def tolerance_text(row: Row) -> str:
    """The tolerance of a row as table text."""
    if isinstance(row, OrderRow):
        return f"means rise in order; CIs apart where thesis ratio ≥ {row.ci_gap:g}"
    if isinstance(row, CurveRow) and row.tolerance is None:
        return f"last mean {'<' if row.check == 'falls' else '>'} first mean"
    assert row.tolerance is not None
    return row.tolerance.text
