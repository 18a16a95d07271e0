"""Experiments as data: a base scenario, a grid of parameters, seeds per grid point, the
metrics to collect and the report keys to put beside the thesis's values (thesis chapter 6).

An :class:`Experiment` has one or more :class:`Part` s (sub-studies with their own overrides and
:class:`Axis` es); its grid is the concatenation of every part's Cartesian product, then
repeated per dynamics backend (``run.dynamics``: MuJoCo, then the thesis's kinematic model). :class:`Scale` s (``tiny`` for tests,
``small`` for minutes on 2 cores, ``full`` for the thesis's protocol) choose runs per point,
overrides (e.g. a shorter ``run.duration``) and, per axis, which values are swept.

A part may run from its own scenario file (``base``) and only at some scales (``scales``); an
experiment may stop a run early (``stop_when``, e.g. once no task is left), checked every
``stop_check_s`` s of simulated time.
"""

from __future__ import annotations

import itertools
import json
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

from mjswarm.controller_registry import RobotControllerFactory

__all__ = [
    "Axis",
    "Part",
    "Scale",
    "Metric",
    "ReportKey",
    "Experiment",
    "Point",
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
    and its axes (none: a single point). ``base`` (a scenario file relative to the repository)
    replaces the experiment's for this part; ``scales`` are the scales the part runs at (empty:
    all of them); ``scaled`` adds overrides at some scales (scale → overrides)."""

    name: str
    overrides: tuple[str, ...] = ()
    axes: tuple[Axis, ...] = ()
    base: str | None = None
    scales: tuple[str, ...] = ()
    scaled: Mapping[str, tuple[str, ...]] = field(default_factory=dict)

    def runs_at(self, scale: str) -> bool:
        """Whether this part is swept at ``scale``."""
        return not self.scales or scale in self.scales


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
    """A named number in report.json: ``stat`` (mean, std, min, max, median, count, or
    ``all``: true when the metric is non-zero in every finished run, a JSON boolean) of
    ``metric`` over the finished runs matching ``where`` (column → value). ``key`` may be
    dotted (``"concave.reached"``) for a nested object. ``thesis`` is the thesis's value (None
    where it states none); ``note`` says where the value comes from."""

    key: str
    metric: str
    stat: str = "mean"
    where: Mapping[str, Any] = field(default_factory=dict)
    thesis: float | bool | None = None
    unit: str = ""
    note: str = ""


@dataclass(frozen=True)
class Point:
    """One grid point: its id (index in the grid), part, column values, scenario overrides and
    the scenario file they apply to (None: the embedded default, thesis Table 11)."""

    id: int
    part: str
    params: Mapping[str, Any]
    overrides: tuple[str, ...]
    base: str | None = None


DerivedFn = Callable[[list[dict[str, Any]]], dict[str, tuple[float | None, float | None]]]
FigureFn = Callable[["Experiment", dict[str, list[dict[str, Any]]], Any], list[tuple[str, str]]]
StopFn = Callable[[Any], bool]  # (Simulation) -> True once the run has what its metrics need


@dataclass(frozen=True)
class Experiment:
    """A study: see the module docstring. ``derived(rows)`` (optional) returns extra report keys
    ``{key: (value, thesis value)}`` computed from one backend's finished rows (e.g. the §6.4.1
    network's test error); ``figures(exp, rows_by_dynamics, out_dir)`` (optional) writes study
    figures and returns ``(file name, caption)`` pairs. ``stop_when(sim)`` (optional) ends a
    run before ``run.duration`` once it holds, checked every ``stop_check_s`` simulated s.
    ``controller`` (optional, a module-level function) builds each robot's controller instead
    of the scenario's (``Simulation(controller_factory=...)``). ``dynamics`` are the backends
    every point runs on (MuJoCo first)."""

    name: str
    description: str
    section: str
    parts: tuple[Part, ...]
    metrics: tuple[Metric, ...]
    report: tuple[ReportKey, ...] = ()
    scales: Mapping[str, Scale] = field(default_factory=dict)
    base: str | None = None
    overrides: tuple[str, ...] = ()
    dynamics: tuple[str, ...] = DYNAMICS
    derived: DerivedFn | None = None
    figures: FigureFn | None = None
    stop_when: StopFn | None = None
    stop_check_s: float = 10.0
    controller: RobotControllerFactory | None = None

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

    def points(self, scale: str, dynamics: Sequence[str] | None = None) -> list[Point]:
        """The grid at ``scale``: the product of axis values of every part swept at ``scale``,
        once per backend in ``dynamics`` (default: the experiment's; the outer loop)."""
        out: list[Point] = []
        for dyn in self.dynamics if dynamics is None else dynamics:
            for part in self.parts:
                if not part.runs_at(scale):
                    continue
                axes = part.axes
                for combo in itertools.product(*(a.at(scale) for a in axes)):
                    params = {
                        "part": part.name,
                        **{a.name: v for a, v in zip(axes, combo, strict=True)},
                        "dynamics": dyn,
                    }
                    over = (
                        part.overrides
                        + tuple(part.scaled.get(scale, ()))
                        + tuple(o for a, v in zip(axes, combo, strict=True) for o in a.overrides(v))
                    )
                    over += (f"run.dynamics={toml_value(dyn)}",)
                    base = part.base if part.base is not None else self.base
                    out.append(Point(len(out), part.name, params, over, base))
        return out

    def overrides_at(self, scale: str) -> tuple[str, ...]:
        """Experiment-wide overrides at ``scale`` (base overrides, then the scale's)."""
        return self.overrides + self.scale(scale).overrides


def finite(x: float) -> bool:
    return isinstance(x, int | float) and math.isfinite(x)
