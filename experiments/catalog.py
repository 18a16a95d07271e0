"""The catalogue: every registered experiment by name (the studies of thesis chapter 6, one
module per section under ``experiments.studies``, and ``smoke``). The studies build their
:class:`~experiments.registry.Experiment` s from ``experiments.registry``; this module, above
both, lists them."""

from __future__ import annotations

import functools

from experiments.registry import Experiment
from experiments.studies import (
    comm_range,
    coverage,
    fairness,
    fault_tolerance,
    motion,
    smoke,
    target_reaching,
)

__all__ = ["all_experiments", "get_experiment"]


@functools.cache
def all_experiments() -> dict[str, Experiment]:
    """Every registered experiment by name."""
    exps: list[Experiment] = [
        smoke.SMOKE,
        *motion.EXPERIMENTS,
        *coverage.EXPERIMENTS,
        *target_reaching.EXPERIMENTS,
        comm_range.COMM_RANGE,
        fairness.FAIRNESS,
        fault_tolerance.FAULTS,
    ]
    out: dict[str, Experiment] = {}
    for exp in exps:
        if exp.name in out:
            raise ValueError(f"experiment {exp.name!r} registered twice")
        out[exp.name] = exp
    return out


def get_experiment(name: str) -> Experiment:
    """The experiment called ``name``; KeyError naming the known ones otherwise."""
    exps = all_experiments()
    if name not in exps:
        raise KeyError(f"no experiment {name!r} (known: {', '.join(sorted(exps))})")
    return exps[name]
