"""The validation run behind ``mjswarm validate`` (``experiments.validate``): the §6.2-6.5
studies run on each backend and every thesis number of ``experiments.validation_table``
checked against its tolerance, into ``DIR/validation.md`` and ``DIR/validation.json``
(``experiments.validation_report``).

Each study runs through the experiment runner on one backend at a time, kinematic first (the
validation backend), into ``DIR/<study>/<backend>/`` (results.csv, report.md): a validation
that is interrupted or killed resumes where it stopped when the same command is run again.
``--scale`` picks, per study, the study's own scale and seeds (``STUDY_SCALES``); ``--runs``
sets the seeds of every study instead, for every backend or for one (``runs``: backend →
seeds; e.g. 10 kinematic seeds beside 2 MuJoCo ones, as MuJoCo runs cost several times more).
"""

from __future__ import annotations

import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from experiments import validation_report
from experiments.catalog import get_experiment
from experiments.report import status_counts
from experiments.runner import run_sweep
from experiments.validation import compare, evaluate
from experiments.validation_report import RowResult
from experiments.validation_rows import samples
from experiments.validation_table import BACKENDS, ROWS, STUDIES, STUDY_SCALES


@dataclass
class ValidationOutcome:
    """What a validation did: the evaluated rows, the JSON written, whether it was cut short,
    and whether some run raised an error."""

    results: list[RowResult]
    doc: dict[str, Any] | None
    interrupted: bool
    errors: bool
    wall_s: float


def run_validation(
    out: Path,
    scale: str = "small",
    dynamics: Sequence[str] = BACKENDS,
    studies: Sequence[str] = STUDIES,
    runs: Mapping[str, int] | None = None,
    workers: int = 1,
    backend: str = "local",
    ray_address: str | None = None,
    extra: Sequence[str] = (),
    quiet: bool = True,
) -> ValidationOutcome:
    """Run (or resume) every study of ``studies`` on every backend of ``dynamics``, and write
    the validation files after each study (``meta.complete`` false until the last); see the
    module docstring."""
    t0 = time.perf_counter()
    dynamics = [d for d in BACKENDS if d in dynamics]
    plan = {s: STUDY_SCALES[scale][s] for s in STUDIES if s in studies}
    data: dict[str, dict[str, list[dict[str, Any]]]] = {d: {} for d in dynamics}
    meta_studies: dict[str, Any] = {}
    errors = False
    results: list[RowResult] = []
    doc: dict[str, Any] | None = None
    todo = [(dyn, study) for dyn in dynamics for study in plan]
    for k, (dyn, study) in enumerate(todo):
        study_scale, study_runs = plan[study]
        n = (runs or {}).get(dyn, study_runs)
        folder = out / study / dyn
        outcome = run_sweep(
            get_experiment(study),
            folder,
            scale=study_scale,
            runs=n,
            workers=workers,
            backend=backend,
            ray_address=ray_address,
            extra=extra,
            quiet=quiet,
            dynamics=(dyn,),
        )
        if outcome.interrupted:
            return ValidationOutcome(results, doc, True, errors, time.perf_counter() - t0)
        data[dyn][study] = outcome.rows
        errors |= any(r["status"] == "error" for r in outcome.rows)
        entry = meta_studies.setdefault(
            study, {"scale": study_scale, "runs": {}, "folders": {}, "status": {}, "run_wall_s": {}}
        )
        entry["runs"][dyn] = n
        entry["folders"][dyn] = str(folder.relative_to(out))
        entry["status"][dyn] = status_counts(outcome.rows)
        entry["run_wall_s"][dyn] = round(sum(r["wall_s"] for r in outcome.rows), 1)
        results = evaluate_all(data, [d for d in dynamics if data[d]])
        meta = {
            "scale": scale,
            "dynamics": [d for d in dynamics if data[d]],
            "set": list(extra),
            "complete": k == len(todo) - 1,
            "studies": meta_studies,
            "wall_s": round(time.perf_counter() - t0, 1),
        }
        doc = validation_report.write(out, results, meta)  # after every study: a partial table
    return ValidationOutcome(results, doc, False, errors, time.perf_counter() - t0)


def evaluate_all(
    data: dict[str, dict[str, list[dict[str, Any]]]], dynamics: Sequence[str]
) -> list[RowResult]:
    """Every table row evaluated on each backend of ``dynamics`` that has run all its studies
    (``data``: backend → study → results rows); rows no backend can answer yet are left out.
    MuJoCo is compared with kinematic where both answered."""
    results = []
    for row in ROWS:
        studies = {s.study for s in samples(row)}
        have = [d for d in dynamics if studies <= set(data.get(d, {}))]
        if not have:
            continue
        outcomes = {d: evaluate(row, data[d]) for d in have}
        comparison = None
        if set(have) == set(BACKENDS):
            comparison = compare(
                row, data["mujoco"], data["kinematic"], outcomes["mujoco"], outcomes["kinematic"]
            )
        results.append(RowResult(row, outcomes, comparison))
    return results
