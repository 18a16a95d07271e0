"""Sweep speed-up benchmark (``mjswarm bench --sweep RUNS``; issue 8: a 100-run sweep on 2
workers in at most 0.55 × the time on 1 worker).

The same sweep — an experiment of ``experiments/`` with ``RUNS`` runs spread over its grid
points — is run twice, side by side in one call, into two fresh output folders:

- on 1 worker (``run_sweep(workers=1)``: the runs one after the other in this process);
- on ``workers`` workers (a pool of spawned processes).

It reports both wall times, their ratio, the per-run mean, and whether the two ``results.csv``
are the same row for row (every column but ``wall_s``, which is timing).
"""

from __future__ import annotations

import csv
import math
import os
import tempfile
import time
from pathlib import Path
from typing import Any

from experiments.catalog import get_experiment
from experiments.runner import run_sweep

SWEEP_EXPERIMENT = "smoke"
SWEEP_SECONDS = 60.0  # simulated s per run (the smoke study's full scale)


def _rows(path: Path) -> list[dict[str, str]]:
    with path.open(newline="") as f:
        return [{k: v for k, v in row.items() if k != "wall_s"} for row in csv.DictReader(f)]


def sweep_case(
    runs: int = 100,
    seconds: float = SWEEP_SECONDS,
    workers: int = 2,
    experiment: str = SWEEP_EXPERIMENT,
) -> dict[str, Any]:
    """Time ``experiment`` with about ``runs`` runs of ``seconds`` simulated s on 1 worker and
    on ``workers`` workers. Returns ``{"experiment", "runs", "run_seconds", "workers",
    "wall_s_1", "wall_s_n", "ratio", "run_wall_s_mean", "identical_rows", "load_average"}``
    (``ratio`` = wall_s_n / wall_s_1; the issue's target is ≤ 0.55 for 2 workers)."""
    exp = get_experiment(experiment)
    points = len(exp.points("small"))
    per_point = max(1, math.ceil(runs / points))
    extra = (f"run.duration={seconds}",)
    load0 = os.getloadavg()[0]
    walls = {}
    rows = {}
    with tempfile.TemporaryDirectory(prefix="mjswarm-sweep-") as tmp:
        for n in (1, workers):
            out = Path(tmp) / f"workers-{n}"
            t0 = time.perf_counter()
            outcome = run_sweep(
                exp, out, "small", per_point, workers=n, extra=extra, quiet=True, report=False
            )
            walls[n] = time.perf_counter() - t0
            if outcome.interrupted:
                raise RuntimeError("the sweep benchmark was interrupted")
            rows[n] = _rows(out / "results.csv")
    done = len(rows[1])
    return {
        "experiment": experiment,
        "runs": done,
        "run_seconds": seconds,
        "workers": workers,
        "wall_s_1": walls[1],
        "wall_s_n": walls[workers],
        "ratio": walls[workers] / walls[1],
        "run_wall_s_mean": walls[1] / max(done, 1),
        "identical_rows": rows[1] == rows[workers],
        "load_average": [load0, os.getloadavg()[0]],
    }


def format_sweep(case: dict[str, Any]) -> str:
    """One line of text for a sweep case."""
    return (
        f"sweep: {case['runs']} runs of {case['run_seconds']:g} s ({case['experiment']}): "
        f"1 worker {case['wall_s_1']:.1f} s, {case['workers']} workers {case['wall_s_n']:.1f} s, "
        f"ratio {case['ratio']:.3f}; rows identical: {case['identical_rows']}; "
        f"load {case['load_average'][0]:.1f}-{case['load_average'][1]:.1f}"
    )
