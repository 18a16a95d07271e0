"""The experiment runner: ``mjswarm experiment NAME`` sweeps an experiment's grid × seeds on a
local process pool or on Ray, writes one row per finished run, resumes, and reports.

A run is the pure function :func:`run_one`: scenario = the experiment's base + its overrides +
the scale's + the user's ``--set`` + the grid point's + ``run.seed``; one ``Simulation``; the
experiment's metrics. Seeds: run ``r`` (0-based) of every grid point uses seed ``base + r``,
``base`` being the scenario's ``run.seed`` (0 unless ``--set run.seed=...``), so points are
compared on common random numbers and a larger ``--runs`` only adds seeds.

``DIR/results.csv`` holds one row per finished run (status ``ok``, ``unstable`` or ``error``
with its reason), sorted by (point, seed) and rewritten atomically after every run, so that the
same command run again skips what is done; ``DIR/sweep.json`` records what the folder holds.
Rows do not depend on the backend or the worker count (apart from ``wall_s``).

Backends: ``local`` runs in this process (``--workers 1``) or on a pool of spawned processes;
``ray`` submits each run as a Ray task to a local Ray it starts (``--workers`` CPUs) or to the
cluster at ``--ray-address``, whose nodes need mjswarm installed (``pip install -e .[ray]``).

An experiment with ``stop_when`` runs in slices of ``stop_check_s`` simulated seconds and
stops once the rule holds (e.g. no task left), so that ``run.duration`` is only a cap.

Exit status: 0 the sweep is complete (unstable runs are results), 1 some run raised an error,
2 bad input, 130 interrupted.
"""

from __future__ import annotations

import argparse
import csv
import hashlib
import io
import json
import math
import os
import signal
import sys
import tempfile
import time
import traceback
from collections.abc import Iterable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from experiments.catalog import all_experiments, get_experiment
from experiments.registry import SCALES, Experiment, Point
from experiments.report import write_report
from mjswarm.cli_options import add_set_option
from mjswarm.interrupts import STOP_SIGNALS, die_with_parent, interrupt_on_signals, signals_held
from mjswarm.outputs import write_json_atomic, write_text_atomic
from mjswarm.paths import ROOT
from mjswarm.scenario import load_scenario, parse_override

EXIT_OK, EXIT_FAILED, EXIT_BAD_INPUT, EXIT_INTERRUPTED = 0, 1, 2, 130
FINAL = ("ok", "unstable", "error")

EXPERIMENT_HELP = (
    "Run a thesis study (chapter 6) as a sweep: every grid point x seeds, on a local process pool "
    "or Ray. Writes DIR/results.csv as runs finish (re-running the same command resumes), then "
    "DIR/report.md and DIR/report.json beside the thesis's values. Exit status: 0 complete, "
    "1 some run raised an error, 2 bad input, 130 interrupted."
)


class SweepError(Exception):
    """Bad input for a sweep (reported as one ``error:`` line, exit status 2)."""


class WorkerLost(Exception):
    """A worker process died (e.g. killed for memory); finished rows are kept (exit status 1)."""


# -- one run ------------------------------------------------------------------------------------

_INTERRUPTED = False  # set in a worker by SIGINT: its remaining runs return at once
_IN_RUN = False


def _on_sigint(signum: int, frame: Any) -> None:
    global _INTERRUPTED
    _INTERRUPTED = True
    if _IN_RUN:
        raise KeyboardInterrupt


def _worker_init(parent: int | None = None) -> None:
    """A pool worker: SIGINT, SIGTERM and SIGHUP interrupt its run (which returns status
    ``interrupted``, never a row); it dies with its parent (``parent``: the sweep's pid)."""
    for s in STOP_SIGNALS:
        signal.signal(s, _on_sigint)
    die_with_parent(parent)


def _describe(err: BaseException) -> str:
    where = traceback.extract_tb(err.__traceback__)
    at = f" (at {Path(where[-1].filename).name}:{where[-1].lineno})" if where else ""
    text = f"{type(err).__name__}: {err}{at}".replace("\n", " ")
    return text[:400]


def scenario_overrides(
    exp: Experiment, point: Point, seed: int, scale: str, extra: Sequence[str] = ()
) -> tuple[str, ...]:
    """Every override of one run, in the order applied (later wins)."""
    return exp.overrides_at(scale) + tuple(extra) + point.overrides + (f"run.seed={seed}",)


def _base_path(base: str | None) -> Path | None:
    if base is None:
        return None
    return ROOT / base


def build_scenario(exp: Experiment, point: Point, seed: int, scale: str, extra: Sequence[str] = ()):
    """The validated Scenario of one run (ScenarioError on a bad override)."""
    return load_scenario(_base_path(point.base), scenario_overrides(exp, point, seed, scale, extra))


def simulate(exp: Experiment, sim: Any):
    """Run ``sim`` to its ``run.duration``, or, for an experiment with ``stop_when``, in slices of
    ``stop_check_s`` s until the rule holds or the duration is used up. Returns the RunResult
    (its summary has the simulated time actually run)."""
    total = sim.scenario.run.duration
    if exp.stop_when is None:
        return sim.run()
    while True:
        left = total - sim.time
        result = sim.run(min(exp.stop_check_s, left))
        if result.status != "ok" or total - sim.time < 0.5 * sim.dt or exp.stop_when(sim):
            return result


def run_one(
    experiment: str | Experiment, point: Point, seed: int, scale: str, extra: Sequence[str] = ()
) -> dict[str, Any]:
    """Run one grid point with one seed; never raises (but on KeyboardInterrupt returns status
    ``interrupted``). Returns ``{"point", "seed", <metric>: float, "status", "reason",
    "wall_s"}``; metrics are NaN unless the status is ``ok``."""
    global _IN_RUN
    exp = get_experiment(experiment) if isinstance(experiment, str) else experiment
    t0 = time.perf_counter()
    values = {m.name: math.nan for m in exp.metrics}
    status, reason = "error", ""
    if _INTERRUPTED:
        return {
            "point": point.id,
            "seed": seed,
            **values,
            "status": "interrupted",
            "reason": "",
            "wall_s": 0.0,
        }
    _IN_RUN = True
    try:
        # lazy: mujoco loads with the first run, not with `mjswarm`'s parser (which imports
        # this module before `--video` picks MUJOCO_GL)
        from mjswarm.sim import Simulation

        sim = Simulation(
            build_scenario(exp, point, seed, scale, extra), controller_factory=exp.controller
        )
        sim.spill_to(tempfile.gettempdir())  # the trajectory on disk: memory flat in run length
        result = simulate(exp, sim)
        status, reason = result.status, result.reason or ""
        if status == "ok":
            for metric in exp.metrics:
                try:
                    values[metric.name] = float(metric.fn(result.summary, sim))
                except Exception as err:  # noqa: BLE001 - a failing metric is the run's error
                    status, reason = "error", f"metric {metric.name}: {_describe(err)}"
                    values = {m.name: math.nan for m in exp.metrics}
                    break
    except KeyboardInterrupt:
        status, reason = "interrupted", ""
    except Exception as err:  # noqa: BLE001 - a crashing run is a row, the sweep goes on
        status, reason = "error", _describe(err)
    finally:
        _IN_RUN = False
    return {
        "point": point.id,
        "seed": seed,
        **values,
        "status": status,
        "reason": reason,
        "wall_s": round(time.perf_counter() - t0, 3),
    }


# -- backends -----------------------------------------------------------------------------------


@dataclass(frozen=True)
class Job:
    """One run to do."""

    point: Point
    seed: int


def _job_args(exp: Experiment, job: Job, scale: str, extra: tuple[str, ...]) -> tuple:
    registered = all_experiments().get(exp.name) is exp
    return (exp.name if registered else exp, job.point, job.seed, scale, extra)


def _error_row(job: Job, exp: Experiment, reason: str) -> dict[str, Any]:
    return {
        "point": job.point.id,
        "seed": job.seed,
        **{m.name: math.nan for m in exp.metrics},
        "status": "error",
        "reason": reason[:400],
        "wall_s": 0.0,
    }


def run_inline(
    exp: Experiment, jobs: Sequence[Job], scale: str, extra: tuple[str, ...]
) -> Iterator[tuple[Job, dict]]:
    """Runs in this process, one after the other (``--workers 1``)."""
    for job in jobs:
        row = run_one(*_job_args(exp, job, scale, extra))
        if row["status"] == "interrupted":
            raise KeyboardInterrupt
        yield job, row


def run_pool(
    exp: Experiment, jobs: Sequence[Job], scale: str, extra: tuple[str, ...], workers: int
) -> Iterator[tuple[Job, dict]]:
    """Runs on a pool of ``workers`` fresh (spawned) processes, yielded as they finish."""
    import multiprocessing
    from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
    from concurrent.futures.process import BrokenProcessPool

    pool = ProcessPoolExecutor(
        max_workers=workers,
        mp_context=multiprocessing.get_context("spawn"),
        initializer=_worker_init,
        initargs=(os.getpid(),),
    )
    futures = {pool.submit(run_one, *_job_args(exp, job, scale, extra)): job for job in jobs}
    pending = set(futures)
    try:
        while pending:
            done, pending = wait(pending, return_when=FIRST_COMPLETED)
            for fut in sorted(done, key=lambda f: (futures[f].point.id, futures[f].seed)):
                yield futures[fut], fut.result()
    except BrokenProcessPool as err:
        raise WorkerLost(
            f"a worker process died ({err}); run the same command again to resume"
        ) from None
    except KeyboardInterrupt:
        _stop_pool(pool)
        for fut in pending:  # runs that finished while we were stopping are kept
            if fut.done() and not fut.cancelled() and fut.exception() is None:
                yield futures[fut], fut.result()
        raise
    except GeneratorExit:  # closed early (the caller was interrupted): stop the runs too
        _stop_pool(pool)
        raise
    finally:
        pool.shutdown(wait=False, cancel_futures=True)


POOL_STOP_S = 15.0  # s a stopping worker may take to return before it is killed


def _stop_pool(pool: Any) -> None:
    """Stop a pool on an interrupt: cancel what has not started, interrupt (SIGTERM) the runs
    in progress (they return status ``interrupted``), wait up to ``POOL_STOP_S`` for the
    workers to exit, kill those that did not, and shut the pool down."""
    procs = list((getattr(pool, "_processes", None) or {}).values())
    pool.shutdown(wait=False, cancel_futures=True)
    for proc in procs:
        if proc.is_alive():
            try:
                os.kill(proc.pid, signal.SIGTERM)  # silent in a worker not started yet
            except (ProcessLookupError, PermissionError):
                pass
    deadline = time.monotonic() + POOL_STOP_S
    for proc in procs:
        proc.join(max(0.0, deadline - time.monotonic()))
        if proc.is_alive():
            proc.kill()
            proc.join(1.0)
    pool.shutdown(wait=True)


def run_ray(
    exp: Experiment,
    jobs: Sequence[Job],
    scale: str,
    extra: tuple[str, ...],
    workers: int,
    address: str | None,
) -> Iterator[tuple[Job, dict]]:
    """Runs as Ray tasks: on the cluster at ``address``, or on a local Ray started with
    ``workers`` CPUs. Usage statistics are off; Ray is shut down at the end."""
    os.environ["RAY_USAGE_STATS_ENABLED"] = "0"
    try:
        import ray
    except ImportError as err:
        raise SweepError("--backend ray needs Ray: pip install 'ray[default]==2.60.0'") from err
    import logging

    kwargs: dict[str, Any] = {
        "include_dashboard": False,
        "log_to_driver": False,
        "logging_level": logging.WARNING,
    }
    if address:
        ray.init(address=address, **kwargs)
    else:
        ray.init(num_cpus=workers, **kwargs)
    try:
        remote = ray.remote(num_cpus=1, max_retries=0)(run_one)
        refs = {remote.remote(*_job_args(exp, job, scale, extra)): job for job in jobs}
        pending = list(refs)
        try:
            while pending:
                done, pending = ray.wait(pending, num_returns=1)
                for ref in done:
                    try:
                        row = ray.get(ref)
                    except Exception as err:  # noqa: BLE001 - a lost worker is that run's error
                        row = _error_row(refs[ref], exp, f"ray: {type(err).__name__}: {err}")
                    yield refs[ref], row
        finally:
            for ref in pending:
                ray.cancel(ref, force=True)
    finally:
        ray.shutdown()


# -- results.csv --------------------------------------------------------------------------------


def _fmt(value: Any) -> str:
    if value is None:
        return ""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return repr(value)
    return str(value)


def _parse_float(text: str) -> float:
    return float(text) if text else math.nan


class ResultsFile:
    """``results.csv``: one row per finished run, keyed by (point, seed), rewritten atomically
    (temporary file + ``os.replace``) after each run."""

    def __init__(self, path: Path, exp: Experiment) -> None:
        self.path = path
        self.exp = exp
        self.params = ["part", *exp.axis_names(), "dynamics"]
        self.metrics = [m.name for m in exp.metrics]
        self.columns = ["point", "seed", *self.params, *self.metrics, "status", "reason", "wall_s"]
        self.rows: dict[tuple[int, int], dict[str, str]] = {}
        self._lines: dict[tuple[int, int], str] = {}  # each row's CSV text, formatted once

    def _keep(self, key: tuple[int, int], cells: dict[str, str]) -> None:
        buf = io.StringIO()
        csv.DictWriter(buf, fieldnames=self.columns, lineterminator="\n").writerow(cells)
        self.rows[key] = cells
        self._lines[key] = buf.getvalue()

    def load(self, points: Sequence[Point]) -> None:
        """Read finished rows; SweepError if the file is another experiment's or grid's."""
        if not self.path.exists():
            return
        with self.path.open(newline="") as f:
            reader = csv.DictReader(f)
            if reader.fieldnames != self.columns:
                raise SweepError(
                    f"{self.path}: columns differ from experiment {self.exp.name!r}'s; "
                    "use another --out"
                )
            for raw in reader:
                if raw["status"] not in FINAL:
                    continue
                pid = int(raw["point"])
                if pid < len(points):
                    expect = self._param_cells(points[pid])
                    if any(raw[k] != v for k, v in expect.items()):
                        raise SweepError(
                            f"{self.path}: point {pid} has other parameters than this "
                            "grid's; use another --out"
                        )
                self._keep((pid, int(raw["seed"])), raw)

    def _param_cells(self, point: Point) -> dict[str, str]:
        return {k: _fmt(point.params.get(k)) for k in self.params}

    def add(self, point: Point, row: dict[str, Any]) -> None:
        cells = {"point": str(point.id), "seed": str(row["seed"]), **self._param_cells(point)}
        cells.update({m: _fmt(float(row[m])) for m in self.metrics})
        cells.update(status=row["status"], reason=row["reason"], wall_s=_fmt(float(row["wall_s"])))
        self._keep((point.id, int(row["seed"])), cells)
        self.write()

    def write(self) -> None:
        buf = io.StringIO()
        csv.writer(buf, lineterminator="\n").writerow(self.columns)
        write_text_atomic(
            self.path, buf.getvalue() + "".join(self._lines[k] for k in sorted(self._lines))
        )

    def typed(self, points: Sequence[Point], seeds: Iterable[int]) -> list[dict[str, Any]]:
        """Rows of the current grid and seeds with typed values (parameters from the points)."""
        wanted = set(seeds)
        out = []
        for (pid, seed), raw in sorted(self.rows.items()):
            if pid >= len(points) or seed not in wanted:
                continue
            row: dict[str, Any] = {"point": pid, "seed": seed, **points[pid].params}
            row.update({m: _parse_float(raw[m]) for m in self.metrics})
            row.update(
                status=raw["status"], reason=raw["reason"], wall_s=_parse_float(raw["wall_s"])
            )
            out.append(row)
        return out


# -- the sweep ----------------------------------------------------------------------------------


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
    base_seed = load_scenario(_base_path(exp.base), exp.overrides_at(scale) + extra).run.seed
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


# -- command line -------------------------------------------------------------------------------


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
    try:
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
    except SweepError as err:
        print(f"error: {err}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except WorkerLost as err:
        print(f"error: {err}", file=sys.stderr)
        return EXIT_FAILED
    c = outcome.counts
    if outcome.interrupted:
        print(
            f"interrupted: {outcome.done} runs finished now, {outcome.skipped} before; the same "
            f"command resumes → {out / 'results.csv'}",
            file=sys.stderr,
        )
        return EXIT_INTERRUPTED
    if not args.quiet:
        print(
            f"{outcome.done} runs ({c['ok']} ok, {c['unstable']} unstable, {c['error']} error), "
            f"{outcome.skipped} already done → {out / 'report.md'}",
            file=sys.stderr,
        )
    if any(r["status"] == "error" for r in outcome.rows):
        print(
            f"error: some runs failed; their reasons are in {out / 'results.csv'}", file=sys.stderr
        )
        return EXIT_FAILED
    return EXIT_OK
