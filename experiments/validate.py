"""``mjswarm validate``: the §6.2-6.5 studies run on each backend and every thesis number of
``experiments.validation_table`` checked against its tolerance, into ``DIR/validation.md`` and
``DIR/validation.json``. The options and the exit status are here; the run is
``experiments.validation_run`` (imported when the command runs, as scipy is slow to import).

Exit status: 0 complete (FAIL rows are results, not errors), 1 some run raised an error (the
files are still written), 2 bad input, 130 interrupted.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path

from experiments.sweep_cli import (
    EXIT_BAD_INPUT,
    SweepEnd,
    add_pool_options,
    sweep_exit_status,
)
from experiments.validation_table import BACKENDS, STUDIES, STUDY_SCALES
from mjswarm.cli_options import add_set_option

DYNAMICS_CHOICES = {"both": BACKENDS, "kinematic": ("kinematic",), "mujoco": ("mujoco",)}

VALIDATE_HELP = (
    "Run the thesis's §6.2-6.5 studies (coverage Tables 7-9, target reaching Figs 67-72, "
    "communication range Figs 74-75, fairness Table 16, faults Tables 17-23) on the kinematic "
    "and MuJoCo backends and check every thesis number against its tolerance: DIR/validation.md "
    "and DIR/validation.json (thesis, ours with 95 % CI and n, PASS/FAIL; MuJoCo against "
    "kinematic). Each study's runs are in DIR/STUDY/BACKEND/results.csv; the same command "
    "resumes. Exit status: 0 complete, 1 some run raised an error, 2 bad input, 130 interrupted."
)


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
    add_pool_options(p)
    p.add_argument(
        "--runs",
        action="append",
        metavar="[BACKEND=]N",
        help="seeds per grid point of every study (default: the scale's); BACKEND=N sets one "
        "backend's, repeatable (e.g. --runs 10 --runs mujoco=2)",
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


def parse_runs(values: Sequence[str]) -> dict[str, int]:
    """``--runs`` values (``N`` for every backend, ``BACKEND=N`` for one; later ones win) →
    backend → seeds per grid point. ValueError says which value is wrong and why."""
    runs: dict[str, int] = {}
    for value in values:
        name, sep, count = value.rpartition("=")
        names = (name,) if sep else BACKENDS
        if sep and name not in BACKENDS:
            raise ValueError(f"{value!r}: backend {name!r} is not one of {', '.join(BACKENDS)}")
        try:
            n = int(count)
        except ValueError:
            raise ValueError(
                f"{value!r}: expected a whole number of seeds, got {count!r}"
            ) from None
        if n < 1:
            raise ValueError(f"{value!r}: expected at least 1 seed, got {n}")
        runs.update(dict.fromkeys(names, n))
    return runs


def command(args: argparse.Namespace) -> int:
    """``mjswarm validate``: the exit status."""
    if args.workers < 1:
        print(f"error: --workers: expected at least 1, got {args.workers}", file=sys.stderr)
        return EXIT_BAD_INPUT
    try:
        runs = parse_runs(args.runs or ())
    except ValueError as e:
        print(f"error: --runs: {e}", file=sys.stderr)
        return EXIT_BAD_INPUT
    out = Path(args.out) if args.out else Path("runs") / f"validation-{args.scale}"
    from experiments.validation_run import run_validation  # lazy: scipy, only when validating

    def sweep() -> SweepEnd:
        outcome = run_validation(
            out,
            scale=args.scale,
            dynamics=DYNAMICS_CHOICES[args.dynamics],
            studies=args.studies or STUDIES,
            runs=runs,
            workers=args.workers,
            backend=args.backend,
            ray_address=args.ray_address,
            extra=args.overrides,
            quiet=args.quiet,
        )
        done = None
        if not outcome.interrupted and not args.quiet and outcome.doc is not None:
            counts = outcome.doc["meta"]["verdicts"]
            text = "; ".join(
                f"{b}: {c['PASS']} PASS, {c['FAIL']} FAIL, {c['n/a']} n/a"
                for b, c in counts.items()
            )
            done = f"{text} ({outcome.wall_s:.0f} s) → {out / 'validation.md'}"
        return SweepEnd(
            interrupted=outcome.interrupted,
            failed=outcome.errors,
            resume=f"the same command resumes → {out}",
            reasons=f"{out}/*/*/results.csv",
            done=done,
        )

    return sweep_exit_status(sweep)
