"""Experiments as data: a base scenario, a grid of parameters, seeds per grid point, the
metrics to collect and the report keys to put beside the thesis's values (thesis chapter 6).

An :class:`Experiment` has one or more :class:`Part` s (sub-studies with their own overrides and
:class:`Axis` es); its grid is the concatenation of every part's Cartesian product, then
repeated per dynamics backend (``run.dynamics``: MuJoCo first, then kinematic where it exists),
so that adding a backend later only appends points. :class:`Scale` s (``tiny`` for tests,
``small`` for minutes on 2 cores, ``full`` for the thesis's protocol) choose runs per point,
overrides (e.g. a shorter ``run.duration``) and, per axis, which values are swept.

``requires`` names the features a study needs (see :func:`available_features`); the runner
refuses an experiment whose features are missing.
"""

from __future__ import annotations

import functools
import importlib.util
import itertools
import json
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

__all__ = [
    "Axis",
    "Part",
    "Scale",
    "Metric",
    "ReportKey",
    "Experiment",
    "Point",
    "all_experiments",
    "get_experiment",
    "available_features",
    "missing_features",
    "SCALES",
]

SCALES = ("tiny", "small", "full")
DYNAMICS = ("mujoco", "kinematic")

Summary = dict[str, Any]
MetricFn = Callable[[Summary, Any], float]  # (summary.json dict, Simulation) -> number


def toml_value(value: Any) -> str:
    """``value`` as a TOML literal for a ``KEY=VALUE`` override."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int | float):
        return repr(value)
    if isinstance(value, str):
        return json.dumps(value)
    if isinstance(value, Sequence):
        return "[" + ", ".join(toml_value(v) for v in value) + "]"
    raise TypeError(f"cannot write {value!r} as TOML")


@dataclass(frozen=True)
class Axis:
    """One swept parameter, its column ``name`` in results.csv.

    A value becomes overrides in one of three ways: ``levels`` maps each (named) value to its
    overrides; else every ``{v}`` in ``template`` is replaced by the value
    (``'tasks.specs=[{count={v}}]'``); else ``key`` (a dotted scenario key) is set to it. ``values`` are the full-scale
    (thesis) values; ``scaled`` gives other scales a subset (e.g. ``{"small": (5, 15)}``).
    """

    name: str
    values: tuple[Any, ...]
    key: str | None = None
    template: str | None = None
    levels: Mapping[Any, tuple[str, ...]] = field(default_factory=dict)
    scaled: Mapping[str, tuple[Any, ...]] = field(default_factory=dict)

    def at(self, scale: str) -> tuple[Any, ...]:
        """The values swept at ``scale``."""
        return tuple(self.scaled.get(scale, self.values))

    def overrides(self, value: Any) -> tuple[str, ...]:
        """Scenario overrides that set this axis to ``value``."""
        if self.levels:
            return tuple(self.levels[value])
        if self.template is not None:
            return (self.template.replace("{v}", toml_value(value)),)
        if self.key is not None:
            return (f"{self.key}={toml_value(value)}",)
        raise ValueError(f"axis {self.name!r} has neither levels, template nor key")


@dataclass(frozen=True)
class Part:
    """A sub-study: its ``name`` (the ``part`` column), overrides on top of the experiment's,
    and its axes (none: a single point)."""

    name: str
    overrides: tuple[str, ...] = ()
    axes: tuple[Axis, ...] = ()


@dataclass(frozen=True)
class Scale:
    """``runs`` seeds per grid point and the overrides used at this scale."""

    runs: int
    overrides: tuple[str, ...] = ()


@dataclass(frozen=True)
class Metric:
    """A number extracted from a finished run: ``fn(summary, sim)``; NaN where undefined (e.g.
    95 % coverage never reached). ``unit`` for tables."""

    name: str
    fn: MetricFn
    unit: str = ""
    description: str = ""


@dataclass(frozen=True)
class ReportKey:
    """A named number in report.json: ``stat`` (mean, std, min, max, median, count) of
    ``metric`` over the finished runs matching ``where`` (column → value). ``key`` may be
    dotted (``"concave.reached"``) for a nested object. ``thesis`` is the thesis's value (None
    where it states none); ``note`` says where the value comes from."""

    key: str
    metric: str
    stat: str = "mean"
    where: Mapping[str, Any] = field(default_factory=dict)
    thesis: float | None = None
    unit: str = ""
    note: str = ""


@dataclass(frozen=True)
class Point:
    """One grid point: its id (index in the grid), part, column values and scenario overrides."""

    id: int
    part: str
    params: Mapping[str, Any]
    overrides: tuple[str, ...]


DerivedFn = Callable[[list[dict[str, Any]]], dict[str, tuple[float | None, float | None]]]
FigureFn = Callable[["Experiment", dict[str, list[dict[str, Any]]], Any], list[tuple[str, str]]]


@dataclass(frozen=True)
class Experiment:
    """A study: see the module docstring. ``derived(rows)`` (optional) returns extra report keys
    ``{key: (value, thesis value)}`` computed from one backend's finished rows (e.g. the §6.4.1
    network's test error); ``figures(exp, rows_by_dynamics, out_dir)`` (optional) writes study
    figures and returns ``(file name, caption)`` pairs."""

    name: str
    description: str
    section: str
    parts: tuple[Part, ...]
    metrics: tuple[Metric, ...]
    report: tuple[ReportKey, ...] = ()
    scales: Mapping[str, Scale] = field(default_factory=dict)
    base: str | None = None
    overrides: tuple[str, ...] = ()
    requires: tuple[str, ...] = ()
    dynamics: tuple[str, ...] = DYNAMICS
    derived: DerivedFn | None = None
    figures: FigureFn | None = None

    def scale(self, name: str) -> Scale:
        if name not in self.scales:
            raise KeyError(
                f"experiment {self.name!r} has no scale {name!r} (has {', '.join(self.scales)})"
            )
        return self.scales[name]

    def axis_names(self) -> list[str]:
        """Every axis column, in first-seen order over the parts."""
        names: list[str] = []
        for part in self.parts:
            names += [a.name for a in part.axes if a.name not in names]
        return names

    def points(self, scale: str, dynamics: Sequence[str]) -> list[Point]:
        """The grid at ``scale``: every part's product of axis values, once per backend in
        ``dynamics`` (the outer loop, so a backend added later appends ids)."""
        out: list[Point] = []
        for dyn in dynamics:
            for part in self.parts:
                axes = part.axes
                for combo in itertools.product(*(a.at(scale) for a in axes)):
                    params = {
                        "part": part.name,
                        **{a.name: v for a, v in zip(axes, combo, strict=True)},
                        "dynamics": dyn,
                    }
                    over = part.overrides + tuple(
                        o for a, v in zip(axes, combo, strict=True) for o in a.overrides(v)
                    )
                    over += (f"run.dynamics={toml_value(dyn)}",)
                    out.append(Point(len(out), part.name, params, over))
        return out

    def overrides_at(self, scale: str) -> tuple[str, ...]:
        """Experiment-wide overrides at ``scale`` (base overrides, then the scale's)."""
        return self.overrides + self.scale(scale).overrides


# -- features ---------------------------------------------------------------------------------


def _probe_sim(overrides: tuple[str, ...]):
    from mjswarm.scenario import default_scenario
    from mjswarm.sim import Simulation

    base = ("swarm.count=1", "world.size=10", "world.obstacles.walls=false", "run.duration=0.1")
    return Simulation(default_scenario(base + overrides))


def _has_behavior() -> bool:
    """The behavior-based brain (§3.2): ``default_controller`` builds ``controller.name = "behavior"``."""
    import numpy as np

    from mjswarm.robot import drive_params
    from mjswarm.scenario import default_scenario
    from mjswarm.sim import default_controller

    scenario = default_scenario(["swarm.count=1", 'controller.name="behavior"'])
    drive = drive_params(scenario.swarm.max_speed, scenario.swarm.max_turn_rate)
    try:
        default_controller(0, scenario, drive, np.random.default_rng(0))
    except NotImplementedError:
        return False
    return True


def _has_tasks() -> bool:
    """Tasks in the world (§4.1): the simulation builds a TaskManager when tasks are configured."""
    return (
        _probe_sim(
            ('tasks.specs=[{kind="uncorrelated", count=1}]', "tasks.min_separation=0.0")
        ).tasks
        is not None
    )


def _has_kinematic() -> bool:
    """The thesis's kinematic backend (§5.1): ``run.dynamics = "kinematic"`` is not MuJoCo's."""
    return type(_probe_sim(('run.dynamics="kinematic"',)).backend).__name__ != "MujocoBackend"


def _has_auction() -> bool:
    """Market-based allocation (§4.2): the planner's auction module."""
    return importlib.util.find_spec("controllers.planner.auction") is not None


def _has_faults() -> bool:
    """Fault injection (§6.5.3): ``mjswarm.faults`` and a ``faults`` table in the scenario."""
    from mjswarm.scenario import Scenario

    return (
        importlib.util.find_spec("mjswarm.faults") is not None
        and "faults" in Scenario.__dataclass_fields__
    )


FEATURE_PROBES: dict[str, Callable[[], bool]] = {
    "behavior": _has_behavior,
    "tasks": _has_tasks,
    "auction": _has_auction,
    "faults": _has_faults,
    "kinematic": _has_kinematic,
}


@functools.cache
def available_features() -> frozenset[str]:
    """Features of the simulator that exist now, found by probing it (cached per process)."""
    found = set()
    for name, probe in FEATURE_PROBES.items():
        try:
            if probe():
                found.add(name)
        except Exception:  # noqa: BLE001 - a probe that fails means the feature is not usable
            pass
    return frozenset(found)


def missing_features(exp: Experiment) -> list[str]:
    """The features ``exp`` requires that are not available."""
    have = available_features()
    return [f for f in exp.requires if f not in have]


def run_dynamics(exp: Experiment) -> tuple[str, ...]:
    """The backends ``exp`` runs on now: MuJoCo, and kinematic where it exists."""
    have = available_features()
    return tuple(d for d in exp.dynamics if d == "mujoco" or d in have)


# -- the catalogue ----------------------------------------------------------------------------


@functools.cache
def all_experiments() -> dict[str, Experiment]:
    """Every registered experiment by name (the studies of thesis chapter 6, and ``smoke``)."""
    from experiments.studies import allocation, comm_range, coverage, motion, smoke, target_reaching

    exps: list[Experiment] = [
        smoke.SMOKE,
        *motion.EXPERIMENTS,
        *coverage.EXPERIMENTS,
        *target_reaching.EXPERIMENTS,
        comm_range.COMM_RANGE,
        *allocation.EXPERIMENTS,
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


def finite(x: float) -> bool:
    return isinstance(x, int | float) and math.isfinite(x)
