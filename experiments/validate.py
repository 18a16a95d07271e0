"""``mjswarm validate``: the §6.2-6.5 studies run on each backend and every thesis number of
``experiments.validation_table`` checked against its tolerance, into ``DIR/validation.md`` and
``DIR/validation.json`` (``experiments.validation_report``).

Each study runs through the experiment runner on one backend at a time, kinematic first (the
validation backend), into ``DIR/<study>/<backend>/`` (results.csv, report.md): a validation
that is interrupted or killed resumes where it stopped when the same command is run again.
``--scale`` picks, per study, the study's own scale and seeds (``STUDY_SCALES``); ``--runs``
sets the seeds of every study instead.

Exit status: 0 complete (FAIL rows are results, not errors), 1 some run raised an error (the
files are still written), 2 bad input, 130 interrupted.
"""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from experiments import validation_report
from experiments.registry import get_experiment
from experiments.report import status_counts
from experiments.runner import (
    EXIT_BAD_INPUT,
    EXIT_FAILED,
    EXIT_INTERRUPTED,
    EXIT_OK,
    SweepError,
    WorkerLost,
    default_workers,
    run_sweep,
)
from experiments.validation import compare, evaluate
from experiments.validation_report import RowResult
from experiments.validation_table import ROWS, STUDIES, STUDY_SCALES, samples
from mjswarm.cli_options import add_set_option

BACKENDS = ("kinematic", "mujoco")  # the validation backend first
DYNAMICS_CHOICES = {"both": BACKENDS, "kinematic": ("kinematic",), "mujoco": ("mujoco",)}

VALIDATE_HELP = (
    "Run the thesis's §6.2-6.5 studies (coverage Tables 7-9, target reaching Figs 67-72, "
    "communication range Figs 74-75, fairness Table 16, faults Tables 17-23) on the kinematic "
    "and MuJoCo backends and check every thesis number against its tolerance: DIR/validation.md "
    "and DIR/validation.json (thesis, ours with 95 % CI and n, PASS/FAIL; MuJoCo against "
    "kinematic). Each study's runs are in DIR/STUDY/BACKEND/results.csv; the same command "
    "resumes. Exit status: 0 complete, 1 some run raised an error, 2 bad input, 130 interrupted."
)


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
    runs: int | None = None,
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
        n = study_runs if runs is None else runs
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
            study, {"scale": study_scale, "runs": n, "folders": {}, "status": {}}
        )
        entry["folders"][dyn] = str(folder.relative_to(out))
        entry["status"][dyn] = status_counts(outcome.rows)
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


# -- command line -------------------------------------------------------------------------------


def add_arguments(p: argparse.ArgumentParser) -> None:
    """The options of ``mjswarm validate``."""
    p.add_argument(
        "--scale",
        choices=tuple(STUDY_SCALES),
        default="small",
        help="full: the thesis's protocols, >= 10 seeds (hours on 2 cores); small: each study's "
        "small scale (default); tiny: seconds, for tests",
    )
    p.add_argument("--out", metavar="DIR", help="output folder (default: runs/validation-SCALE)")
    p.add_argument(
        "--workers",
        type=int,
        metavar="W",
        default=default_workers(),
        help="parallel runs (default: the cores, %(default)s here)",
    )
    p.add_argument(
        "--backend",
        choices=("local", "ray"),
        default="local",
        help="local process pool (default) or Ray (pip install 'ray[default]')",
    )
    p.add_argument(
        "--ray-address", metavar="ADDR", help="Ray cluster to join (default: start a local one)"
    )
    p.add_argument(
        "--runs",
        type=int,
        metavar="N",
        help="seeds per grid point of every study (default: the scale's)",
    )
    p.add_argument(
        "--dynamics",
        choices=tuple(DYNAMICS_CHOICES),
        default="both",
        help="backends to run: both (default), kinematic (the validation backend) or mujoco",
    )
    p.add_argument(
        "--study",
        dest="studies",
        action="append",
        choices=STUDIES,
        metavar="NAME",
        help=f"run only this study (repeatable; default: all of {', '.join(STUDIES)})",
    )
    add_set_option(p, "override a scenario key for every run")
    p.add_argument("--quiet", action="store_true", help="no progress bars")


def command(args: argparse.Namespace) -> int:
    """``mjswarm validate``: the exit status."""
    if args.workers < 1:
        print(f"error: --workers: expected at least 1, got {args.workers}", file=sys.stderr)
        return EXIT_BAD_INPUT
    if args.runs is not None and args.runs < 1:
        print(f"error: --runs: expected at least 1, got {args.runs}", file=sys.stderr)
        return EXIT_BAD_INPUT
    out = Path(args.out) if args.out else Path("runs") / f"validation-{args.scale}"
    try:
        outcome = run_validation(
            out,
            scale=args.scale,
            dynamics=DYNAMICS_CHOICES[args.dynamics],
            studies=args.studies or STUDIES,
            runs=args.runs,
            workers=args.workers,
            backend=args.backend,
            ray_address=args.ray_address,
            extra=args.overrides,
            quiet=args.quiet,
        )
    except SweepError as err:
        print(f"error: {err}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except WorkerLost as err:
        print(f"error: {err}", file=sys.stderr)
        return EXIT_FAILED
    if outcome.interrupted:
        print(f"interrupted: the same command resumes → {out}", file=sys.stderr)
        return EXIT_INTERRUPTED
    if not args.quiet and outcome.doc is not None:
        counts = outcome.doc["meta"]["verdicts"]
        text = "; ".join(
            f"{b}: {c['PASS']} PASS, {c['FAIL']} FAIL, {c['n/a']} n/a" for b, c in counts.items()
        )
        print(f"{text} ({outcome.wall_s:.0f} s) → {out / 'validation.md'}", file=sys.stderr)
    if outcome.errors:
        print(
            f"error: some runs failed; their reasons are in {out}/*/*/results.csv", file=sys.stderr
        )
        return EXIT_FAILED
    return EXIT_OK
