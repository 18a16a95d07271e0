"""The experiment runner: ``mjswarm experiment NAME`` sweeps an experiment's grid × seeds on a
local process pool or on Ray, writes one row per finished run, resumes, and reports.

A run is the pure function :func:`experiments.single_run.run_one` (scenario = the experiment's
base + its overrides + the scale's + the user's ``--set`` + the grid point's + ``run.seed``; one
``Simulation``; the experiment's metrics). Seeds: run ``r`` (0-based) of every grid point uses seed ``base + r``,
``base`` being the scenario's ``run.seed`` (0 unless ``--set run.seed=...``), so points are
compared on common random numbers and a larger ``--runs`` only adds seeds.

``DIR/results.csv`` (``experiments.results_file``) holds one row per finished run (status
``ok``, ``unstable`` or ``error`` with its reason), sorted by (point, seed) and rewritten
atomically after every run, so that the same command run again skips what is done;
``DIR/sweep.json`` records what the folder holds. Rows do not depend on the backend or the
worker count (apart from ``wall_s``).

Backends (``experiments.sweep_backends``): ``local`` runs in this process (``--workers 1``) or on a pool of spawned processes;
``ray`` submits each run as a Ray task to a local Ray it starts (``--workers`` CPUs) or to the
cluster at ``--ray-address``, whose nodes need mjswarm installed (``pip install -e .[ray]``).

An experiment with ``stop_when`` runs in slices of ``stop_check_s`` simulated seconds and
stops once the rule holds (e.g. no task left), so that ``run.duration`` is only a cap.

The command line is ``experiments.experiment_command`` (exit statuses: ``experiments.sweep_cli``).
"""

from __future__ import annotations

import hashlib
import json
import sys
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from experiments.registry import Experiment, Point
from experiments.report import write_report
from experiments.results_file import FINAL, ResultsFile
from experiments.single_run import base_path, build_scenario
from experiments.sweep_backends import Job, run_inline, run_pool, run_ray
from experiments.sweep_errors import SweepError
from mjswarm.interrupts import interrupt_on_signals, signals_held
from mjswarm.outputs import write_json_atomic
from mjswarm.scenario import load_scenario, parse_override


@dataclass
class SweepOutcome:
    """What a sweep did: runs done now, skipped (already in results.csv), and by status."""

    done: int
    skipped: int
    counts: dict[str, int]
    interrupted: bool
    rows: list[dict[str, Any]]


def definition_digest(exp: Experiment, points: Sequence[Point], scale: str) -> str:
    """A digest of what the runs of ``exp`` at ``scale`` simulate (overrides, scenario files),
    so that a folder is not resumed after the study's definition changed."""
    text = json.dumps(
        [list(exp.overrides_at(scale)), [[p.base, list(p.overrides)] for p in points]]
    )
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def _check_manifest(
    out: Path, exp: Experiment, scale: str, extra: Sequence[str], points: Sequence[Point]
) -> None:
    manifest = {
        "experiment": exp.name,
        "scale": scale,
        "set": list(extra),
        "definition": definition_digest(exp, points, scale),
    }
    path = out / "sweep.json"
    if path.exists():
        old = json.loads(path.read_text())
        for key in manifest:
            if old.get(key) != manifest[key]:
                why = (
                    "the study's definition changed since"
                    if key == "definition"
                    else f"{key} = {old.get(key)!r}, not {manifest[key]!r}"
                )
                raise SweepError(f"{out} holds a sweep with {why}; use another --out")
    write_json_atomic(path, manifest)


def _check_extra(exp: Experiment, points: Sequence[Point], extra: Sequence[str]) -> None:
    swept = {parse_override(o)[0] for p in points for o in p.overrides}
    for text in extra:
        key = parse_override(text)[0]
        if key in swept:
            raise SweepError(f"--set {key}: this key is swept by experiment {exp.name!r}")


def run_sweep(
    exp: Experiment,
    out: Path,
    scale: str = "small",
    runs: int | None = None,
    workers: int = 1,
    backend: str = "local",
    ray_address: str | None = None,
    extra: Sequence[str] = (),
    quiet: bool = True,
    report: bool = True,
    dynamics: Sequence[str] | None = None,
) -> SweepOutcome:
    """Run (or resume) ``exp`` at ``scale`` into ``out``; see the module docstring.
    ``dynamics`` (default: the experiment's) are the backends swept (``run.dynamics``)."""
    extra = tuple(extra)
    sc = exp.scale(scale)
    runs = sc.runs if runs is None else runs
    if runs < 1:
        raise SweepError(f"--runs: expected at least 1, got {runs}")
    dynamics = tuple(exp.dynamics if dynamics is None else dynamics)
    points = exp.points(scale, dynamics)
    _check_extra(exp, points, extra)
    base_seed = load_scenario(base_path(exp.base), exp.overrides_at(scale) + extra).run.seed
    seeds = [base_seed + r for r in range(runs)]
    for p in points:  # every point's scenario is valid before anything runs
        build_scenario(exp, p, seeds[0], scale, extra)
    out.mkdir(parents=True, exist_ok=True)
    _check_manifest(out, exp, scale, extra, points)
    results = ResultsFile(out / "results.csv", exp)
    results.load(points)
    jobs = [Job(p, s) for p in points for s in seeds if (p.id, s) not in results.rows]
    skipped = len(points) * len(seeds) - len(jobs)
    if backend == "ray":
        stream = run_ray(exp, jobs, scale, extra, workers, ray_address)
    elif workers > 1 and len(jobs) > 1:
        stream = run_pool(exp, jobs, scale, extra, min(workers, len(jobs)))
    else:
        stream = run_inline(exp, jobs, scale, extra)
    counts = dict.fromkeys(FINAL, 0)
    interrupted = False
    bar = _progress(len(jobs), exp.name, skipped, quiet)
    # SIGTERM and SIGHUP (a scheduler, a closed terminal) stop the sweep as SIGINT does
    with interrupt_on_signals():
        try:
            for job, row in stream if jobs else ():
                if row["status"] not in FINAL:  # a worker was interrupted: not complete
                    interrupted = True
                    continue
                counts[row["status"]] += 1
                results.add(job.point, row)
                if bar is not None:
                    bar.set_postfix_str(
                        f"unstable {counts['unstable']}, error {counts['error']}", refresh=False
                    )
                    bar.update(1)
        except KeyboardInterrupt:
            interrupted = True
        finally:
            if bar is not None:
                bar.close()
            if hasattr(stream, "close"):
                stream.close()
        with signals_held():
            results.write()  # also when a row was added but an interrupt cut its write short
    rows = results.typed(points, seeds)
    if report and not interrupted:
        write_report(out, exp, rows, scale=scale, dynamics=dynamics, runs=runs)
    return SweepOutcome(sum(counts.values()), skipped, counts, interrupted, rows)


def _progress(total: int, name: str, skipped: int, quiet: bool):
    if quiet or total == 0:
        return None
    from tqdm import tqdm

    desc = f"{name} ({skipped} done before)" if skipped else name
    return tqdm(
        total=total, desc=desc, unit="run", file=sys.stderr, dynamic_ncols=True, mininterval=0.5
    )
