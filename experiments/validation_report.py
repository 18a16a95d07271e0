"""``validation.md`` and ``validation.json``: every row of the validation table with the
thesis's value, its tolerance, ours per backend (mean, 95 % CI, sample size), the verdict, and
MuJoCo's difference from kinematic (see ``experiments.validation``).

validation.json: ``meta`` (scale, backends, ``complete``, per study its scale, seeds per
backend, run status counts and ``run_wall_s``: the runs' own wall time summed, per backend;
verdict counts per backend) and ``rows``, one object per table row: ``id``, ``section``,
``quantity``, ``kind`` (value, ratio, order, curve), ``unit``, ``thesis``, ``tolerance``,
``tolerance_source``, and per backend ``verdict``, ``why``, ``mean``, ``ci`` ([low, high] or
null), ``n`` (finite values), ``runs`` (finished runs), ``x`` (an argmin's axis value) and
``terms`` (every sample the row read: label → mean, ci, n, runs); the ``mujoco`` object also has
``diff_from_kinematic``, ``diff_ci`` and ``differs``.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from experiments.validation import NA, Comparison, Estimate, Outcome
from experiments.validation_rows import (
    CurveRow,
    OrderRow,
    RatioRow,
    Row,
    ValueRow,
    source_text,
    thesis_text,
    tolerance_text,
)
from mjswarm.outputs import write_json_atomic

BACKEND_NAMES = {"kinematic": "kinematic", "mujoco": "MuJoCo"}


@dataclass(frozen=True)
class RowResult:
    """One table row evaluated: its outcome per backend, and MuJoCo against kinematic (None
    unless both ran)."""

    row: Row
    outcomes: Mapping[str, Outcome]
    comparison: Comparison | None


def _kind(row: Row) -> str:
    return {ValueRow: "value", RatioRow: "ratio", OrderRow: "order", CurveRow: "curve"}[type(row)]


def _est_json(e: Estimate) -> dict[str, Any]:
    ci = None if e.low is None or e.high is None else [e.low, e.high]
    return {"mean": e.mean, "ci": ci, "n": e.n, "runs": e.runs}


def _outcome_json(o: Outcome) -> dict[str, Any]:
    out: dict[str, Any] = {"verdict": o.verdict, "why": o.why}
    out.update(_est_json(o.value) if o.value else {"mean": None, "ci": None, "n": 0, "runs": 0})
    out["x"] = o.x
    out["terms"] = {label: _est_json(e) for label, e in o.terms}
    return out


def row_json(res: RowResult) -> dict[str, Any]:
    row = res.row
    thesis = getattr(row, "thesis", None)
    out: dict[str, Any] = {
        "id": row.id,
        "section": row.section,
        "quantity": row.quantity,
        "kind": _kind(row),
        "unit": getattr(row, "unit", ""),
        "thesis": thesis if isinstance(thesis, float | int | type(None)) else thesis_text(row),
        "tolerance": tolerance_text(row),
        "tolerance_source": source_text(row),
    }
    for backend, o in res.outcomes.items():
        out[backend] = _outcome_json(o)
    if res.comparison is not None and "mujoco" in out:
        c = res.comparison
        out["mujoco"].update(
            diff_from_kinematic=c.diff,
            diff_ci=None if c.low is None or c.high is None else [c.low, c.high],
            differs=c.differs,
        )
    return out


def verdict_counts(results: Sequence[RowResult], backend: str) -> dict[str, int]:
    counts = {"PASS": 0, "FAIL": 0, NA: 0}
    for res in results:
        if backend in res.outcomes:
            counts[res.outcomes[backend].verdict] += 1
    return counts


def build_json(results: Sequence[RowResult], meta: Mapping[str, Any]) -> dict[str, Any]:
    backends = list(meta["dynamics"])
    summary = {b: verdict_counts(results, b) for b in backends}
    return {"meta": {**meta, "verdicts": summary}, "rows": [row_json(r) for r in results]}


# -- validation.md ------------------------------------------------------------------------------


def _g(x: float | None) -> str:
    return "–" if x is None else f"{x:.4g}"


def _est_md(e: Estimate | None) -> str:
    if e is None or e.mean is None:
        return "–" if e is None else f"– (0/{e.runs})"
    ci = f" [{_g(e.low)}, {_g(e.high)}]" if e.low is not None else ""
    return (
        f"{_g(e.mean)}{ci} (n={e.n}/{e.runs})" if e.n != e.runs else f"{_g(e.mean)}{ci} (n={e.n})"
    )


def _ours(o: Outcome) -> str:
    """The row's number, or for orderings and trends its terms."""
    if o.value is not None:
        at = f"at {o.x:g}: " if o.x is not None else ""
        return at + _est_md(o.value)
    return "; ".join(f"{label} {_est_md(e)}" for label, e in o.terms) or "–"


def _verdict(o: Outcome) -> str:
    return f"**{o.verdict}**" if o.verdict == "FAIL" else o.verdict


def _differs(c: Comparison | None) -> str:
    if c is None or c.differs is None:
        return "–"
    return "**differs**" if c.differs else "same"


def _cell(text: str) -> str:
    return text.replace("|", "\\|")


def markdown(results: Sequence[RowResult], meta: Mapping[str, Any]) -> str:
    backends = list(meta["dynamics"])
    kin = "kinematic" in backends
    mj = "mujoco" in backends
    lines = [
        "# Validation against the thesis (Akın 2005, §6.2-6.5)",
        "",
        *(
            []
            if meta.get("complete", True)
            else ["**Partial: the validation is still running (or was cut short).**", ""]
        ),
        f"Scale `{meta['scale']}`; backends: {', '.join(BACKEND_NAMES[b] for b in backends)}. "
        "Ours: mean [95 % CI, Student's t over seeds] (n = runs with a value / finished runs). "
        'Kinematic (`run.dynamics = "kinematic"`, the thesis\'s motion model) is the validation '
        "backend; MuJoCo is shown with its difference from kinematic and its 95 % Welch interval, "
        "*differs* when that interval excludes 0 (orderings and trends: when the verdicts differ). "
        "Tolerances marked *chosen* are ours where issue 17 gives none (docs/thesis-notes.md).",
        "",
    ]
    for b in backends:
        c = verdict_counts(results, b)
        lines.append(f"- {BACKEND_NAMES[b]}: {c['PASS']} PASS, {c['FAIL']} FAIL, {c[NA]} n/a")
    lines += [
        "",
        "| study | scale | seeds | " + " | ".join(BACKEND_NAMES[b] for b in backends) + " |",
    ]
    lines.append("|" + "---|" * (3 + len(backends)))
    for name, s in meta["studies"].items():
        cells = []
        for b in backends:
            c = s["status"].get(b, {})
            wall = s.get("run_wall_s", {}).get(b)
            cells.append(
                f"{c.get('ok', 0)} ok, {c.get('unstable', 0)} unstable, {c.get('error', 0)} error"
                + (f"; runs {wall:.0f} s" if wall is not None else "")
            )
        seeds = " / ".join(str(s["runs"][b]) for b in backends if b in s["runs"])
        lines.append(f"| {name} | {s['scale']} | {seeds} | " + " | ".join(cells) + " |")
    head = ["id", "section", "quantity", "thesis", "tolerance"]
    if kin:
        head += ["kinematic", "verdict"]
    if mj:
        head += ["MuJoCo", "MuJoCo verdict"]
    if kin and mj:
        head += ["MuJoCo − kinematic [95 % CI]", "vs kinematic"]
    lines += ["", "## Rows", "", "| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for res in results:
        row = res.row
        unit = getattr(row, "unit", "")
        tol = tolerance_text(row)
        if source_text(row).startswith("chosen"):
            tol += " *chosen*"
        cells = [
            f"`{row.id}`",
            row.section,
            row.quantity + (f" ({unit})" if unit else ""),
            thesis_text(row),
            tol,
        ]
        for b in ("kinematic", "mujoco"):
            if b in backends:
                o = res.outcomes.get(b)
                cells += [_ours(o), _verdict(o)] if o is not None else ["not run yet", "–"]
        if kin and mj:
            c = res.comparison
            if c is not None and c.diff is not None:
                ci = f" [{_g(c.low)}, {_g(c.high)}]" if c.low is not None else ""
                cells.append(f"{c.diff:+.4g}{ci}")
            else:
                cells.append("–")
            cells.append(_differs(c))
        lines.append("| " + " | ".join(_cell(x) for x in cells) + " |")
    lines += ["", "## Why each verdict", ""]
    for res in results:
        whys = "; ".join(f"{BACKEND_NAMES[b]}: {o.why}" for b, o in res.outcomes.items())
        lines.append(f"- `{res.row.id}` ({source_text(res.row)}): {whys}")
    return "\n".join(lines) + "\n"


def write(out: Path, results: Sequence[RowResult], meta: Mapping[str, Any]) -> dict[str, Any]:
    """Write ``out/validation.json`` and ``out/validation.md``; returns the JSON object."""
    doc = build_json(results, meta)
    write_json_atomic(out / "validation.json", doc)
    tmp = out / ".validation.md.tmp"
    tmp.write_text(markdown(results, meta))
    tmp.replace(out / "validation.md")
    return doc
