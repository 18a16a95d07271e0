"""``mjswarm experiment``: its options (``add_arguments``), ``--list`` and the command, which
sweeps one registered study (``experiments.runner.run_sweep``) and returns its exit status
(``experiments.sweep_cli``: 0 complete, 1 some run raised an error, 2 bad input, 130
interrupted).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from experiments.catalog import all_experiments, get_experiment
from experiments.registry import SCALES
from experiments.runner import run_sweep
from experiments.sweep_cli import (
    EXIT_BAD_INPUT,
    EXIT_OK,
    SweepEnd,
    add_pool_options,
    sweep_exit_status,
)
from mjswarm.cli_options import add_set_option

EXPERIMENT_HELP = (
    "Run a thesis study (chapter 6) as a sweep: every grid point x seeds, on a local process pool "
    "or Ray. Writes DIR/results.csv as runs finish (re-running the same command resumes), then "
    "DIR/report.md and DIR/report.json beside the thesis's values. Exit status: 0 complete, "
    "1 some run raised an error, 2 bad input, 130 interrupted."
)


def add_arguments(p: argparse.ArgumentParser) -> None:
    """The options of ``mjswarm experiment``."""
    p.add_argument("name", nargs="?", metavar="NAME", help="experiment to run (see --list)")
    p.add_argument(
        "--list",
        action="store_true",
        help="list the experiments (section, backends, description) and stop",
    )
    p.add_argument(
        "--runs", type=int, metavar="K", help="seeds per grid point (default: the scale's)"
    )
    p.add_argument(
        "--scale",
        choices=SCALES,
        default="small",
        help="small: minutes on 2 cores (default); full: the thesis's protocol; tiny: seconds, for tests",
    )
    add_pool_options(p)
    p.add_argument(
        "--out", metavar="DIR", help="output folder (default: runs/experiments/NAME-SCALE)"
    )
    add_set_option(p, "override a scenario key for every run")
    p.add_argument("--quiet", action="store_true", help="no progress bar")


def list_experiments() -> str:
    """The ``--list`` table: name, section, backends, description."""
    table = [
        (name, exp.section, "+".join(exp.dynamics), exp.description)
        for name, exp in all_experiments().items()
    ]
    widths = [max(len(row[i]) for row in table) for i in range(3)]
    return "\n".join(
        "  ".join(c.ljust(w) for c, w in zip(row[:3], widths, strict=True)) + "  " + row[3]
        for row in table
    )


def command(args: argparse.Namespace) -> int:
    """``mjswarm experiment``: the exit status."""
    if args.list:
        print(list_experiments())
        return EXIT_OK
    if not args.name:
        print("error: expected an experiment NAME (or --list)", file=sys.stderr)
        return EXIT_BAD_INPUT
    try:
        exp = get_experiment(args.name)
    except KeyError as err:
        print(f"error: {err.args[0]}", file=sys.stderr)
        return EXIT_BAD_INPUT
    if args.workers < 1:
        print(f"error: --workers: expected at least 1, got {args.workers}", file=sys.stderr)
        return EXIT_BAD_INPUT
    out = Path(args.out) if args.out else Path("runs") / "experiments" / f"{exp.name}-{args.scale}"

    def sweep() -> SweepEnd:
        outcome = run_sweep(
            exp,
            out,
            scale=args.scale,
            runs=args.runs,
            workers=args.workers,
            backend=args.backend,
            ray_address=args.ray_address,
            extra=args.overrides,
            quiet=args.quiet,
        )
        c = outcome.counts
        done = (
            f"{outcome.done} runs ({c['ok']} ok, {c['unstable']} unstable, {c['error']} error), "
            f"{outcome.skipped} already done → {out / 'report.md'}"
        )
        return SweepEnd(
            interrupted=outcome.interrupted,
            failed=any(r["status"] == "error" for r in outcome.rows),
            resume=f"{outcome.done} runs finished now, {outcome.skipped} before; the same "
            f"command resumes → {out / 'results.csv'}",
            reasons=str(out / "results.csv"),
            done=None if args.quiet else done,
        )

    return sweep_exit_status(sweep)
