"""One run of a sweep, a pure function of its inputs (:func:`run_one`): scenario = the
experiment's base + its overrides + the scale's + the user's ``--set`` + the grid point's +
``run.seed``; one ``Simulation``; the experiment's metrics. It never raises: a crash or a
failing metric is the run's ``error`` row, an interrupt its status ``interrupted``.

A pool worker (``worker_init``) turns SIGINT, SIGTERM and SIGHUP into that interrupt. Times
in s.
"""

from __future__ import annotations

import math
import signal
import tempfile
import time
import traceback
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

from experiments.catalog import get_experiment
from experiments.registry import Experiment, Point
from mjswarm.interrupts import STOP_SIGNALS, die_with_parent
from mjswarm.paths import ROOT
from mjswarm.scenario import Scenario, load_scenario

if TYPE_CHECKING:
    from mjswarm.run_records import RunResult
    from mjswarm.sim import Simulation

_INTERRUPTED = False  # set in a worker by SIGINT: its remaining runs return at once
_IN_RUN = False


def _on_sigint(signum: int, frame: Any) -> None:
    global _INTERRUPTED
    _INTERRUPTED = True
    if _IN_RUN:
        raise KeyboardInterrupt


def worker_init(parent: int | None = None) -> None:
    """A pool worker: SIGINT, SIGTERM and SIGHUP interrupt its run (which returns status
    ``interrupted``, never a row); it dies with its parent (``parent``: the sweep's pid)."""
    for s in STOP_SIGNALS:
        signal.signal(s, _on_sigint)
    die_with_parent(parent)


def _describe(err: BaseException) -> str:
    """``err`` in one line of at most 400 characters, with the file and line it was raised at."""
    where = traceback.extract_tb(err.__traceback__)
    at = f" (at {Path(where[-1].filename).name}:{where[-1].lineno})" if where else ""
    text = f"{type(err).__name__}: {err}{at}".replace("\n", " ")
    return text[:400]


def scenario_overrides(
    exp: Experiment, point: Point, seed: int, scale: str, extra: Sequence[str] = ()
) -> tuple[str, ...]:
    """Every override of one run, in the order applied (later wins)."""
    return exp.overrides_at(scale) + tuple(extra) + point.overrides + (f"run.seed={seed}",)


def base_path(base: str | None) -> Path | None:
    """The scenario file ``base`` (relative to the repository) names; None: the default."""
    if base is None:
        return None
    return ROOT / base


def build_scenario(
    exp: Experiment, point: Point, seed: int, scale: str, extra: Sequence[str] = ()
) -> Scenario:
    """The validated Scenario of one run (ScenarioError on a bad override)."""
    return load_scenario(base_path(point.base), scenario_overrides(exp, point, seed, scale, extra))


def simulate(exp: Experiment, sim: Simulation) -> RunResult:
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
