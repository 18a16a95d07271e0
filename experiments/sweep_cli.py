"""What the sweep commands (``mjswarm experiment``, ``mjswarm validate``) share: their exit
statuses, the options that say where the runs go, and the sweep run with its end mapped to an
exit status and told in one line (:func:`sweep_exit_status`).

Exit status: 0 the sweep is complete (unstable runs and FAIL verdicts are results), 1 some run
raised an error (the sweep still finished) or a worker process was lost, 2 bad input, 130
interrupted (the same command resumes).
"""

from __future__ import annotations

import argparse
import os
import sys
from collections.abc import Callable
from dataclasses import dataclass

from experiments.sweep_errors import SweepError, WorkerLost

EXIT_OK, EXIT_FAILED, EXIT_BAD_INPUT, EXIT_INTERRUPTED = 0, 1, 2, 130


def default_workers() -> int:
    """The cores this process may use."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


def add_pool_options(p: argparse.ArgumentParser) -> None:
    """``--workers``, ``--backend`` and ``--ray-address``: where a sweep's runs go."""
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


@dataclass(frozen=True)
class SweepEnd:
    """How a command's sweep ended and what to tell: ``interrupted`` (then ``resume`` follows
    ``interrupted: ``), else ``done`` (None: nothing to tell, e.g. ``--quiet``) and whether
    some run ``failed`` (its reason is in ``reasons``, a results file or a pattern of them)."""

    interrupted: bool
    failed: bool
    resume: str
    reasons: str
    done: str | None = None


def sweep_exit_status(sweep: Callable[[], SweepEnd]) -> int:
    """Run ``sweep`` (a command's sweep, which says how it ended) and return the command's
    exit status, each end told in one line on stderr: 2 bad input (``SweepError``), 1 a worker
    process lost (``WorkerLost``), 130 interrupted, 1 some run raised an error, else 0."""
    try:
        end = sweep()
    except SweepError as err:
        print(f"error: {err}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except WorkerLost as err:
        print(f"error: {err}", file=sys.stderr)
        return EXIT_FAILED
    if end.interrupted:
        print(f"interrupted: {end.resume}", file=sys.stderr)
        return EXIT_INTERRUPTED
    if end.done is not None:
        print(end.done, file=sys.stderr)
    if end.failed:
        print(f"error: some runs failed; their reasons are in {end.reasons}", file=sys.stderr)
        return EXIT_FAILED
    return EXIT_OK
