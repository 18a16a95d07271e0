"""Where a sweep's runs go, each backend a generator of (job, row) as runs finish: ``run_inline``
(this process, one after the other), ``run_pool`` (a pool of spawned processes; interrupted,
it stops its workers within ``POOL_STOP_S`` s) and ``run_ray`` (Ray tasks, on a local Ray or a
cluster). The rows are the same whichever runs them (apart from ``wall_s``).
"""

from __future__ import annotations

import math
import os
import signal
import time
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from typing import Any

from experiments.catalog import all_experiments
from experiments.registry import Experiment, Point
from experiments.single_run import run_one, worker_init
from experiments.sweep_errors import SweepError, WorkerLost


@dataclass(frozen=True)
class Job:
    """One run to do."""

    point: Point
    seed: int


def _job_args(exp: Experiment, job: Job, scale: str, extra: tuple[str, ...]) -> tuple:
    """``run_one``'s arguments for ``job``: a registered experiment goes by name (a worker
    looks it up), any other as itself."""
    registered = all_experiments().get(exp.name) is exp
    return (exp.name if registered else exp, job.point, job.seed, scale, extra)


def _error_row(job: Job, exp: Experiment, reason: str) -> dict[str, Any]:
    """The ``error`` row of a run that returned nothing (its worker was lost)."""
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
        initializer=worker_init,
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
