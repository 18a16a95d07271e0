"""The controller registry: how the simulator finds the controller a scenario names
(``controller.name``) without importing any controller.

A controller package registers a factory per name as an entry point of the
``mjswarm.controllers`` group (``[project.entry-points."mjswarm.controllers"]`` in
pyproject.toml; the project's own, ``behavior`` and ``waypoint``, live in
``controllers.registration``), or at run time with :func:`register`. The simulator looks the
name up (:func:`lookup`), hands the factory a :class:`SwarmSetup` (the scenario, whose
``controller`` section is the controller's own, the drive, the random streams) and, every
tick, steps the :class:`SwarmController` it returns with all robots' perceptions and inboxes.

What the simulator learns back is the tick's :class:`~mjswarm.types.ControlOutput` per robot
and, for the run's allocation metrics, what the controller's :class:`AllocationObserver`
reports; faults reach a controller only through its perception (device health) and the
actuators, never through its attributes.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from importlib.metadata import EntryPoint, entry_points
from typing import Protocol

import numpy as np

from mjswarm.config_schema import ScenarioError
from mjswarm.messages import Message
from mjswarm.scenario import Scenario
from mjswarm.seeding import SeedStreams
from mjswarm.types import ControlOutput, DiffDriveParams, Perception

__all__ = [
    "ENTRY_POINT_GROUP",
    "AllocationObserver",
    "Controller",
    "RobotControllerFactory",
    "SwarmController",
    "SwarmControllerFactory",
    "SwarmSetup",
    "lookup",
    "register",
    "registered",
]

ENTRY_POINT_GROUP = "mjswarm.controllers"


class Controller(Protocol):
    """One robot's brain: sees only its Perception and inbox."""

    def step(self, perception: Perception, inbox: Sequence[Message]) -> ControlOutput: ...


RobotControllerFactory = Callable[[int, Scenario, DiffDriveParams, np.random.Generator], Controller]
"""``factory(robot_id, scenario, drive, rng) -> Controller``: one robot's controller built by
the caller (scripted robots in tests and experiments) instead of the named controller's own."""


@dataclass(frozen=True)
class SwarmSetup:
    """What a controller factory gets: the resolved ``scenario`` (its ``controller`` section is
    the controller's own; the rest it may read, never change), the robots' primary sensor
    types (``primary_types[i]`` for robot id ``i``), the ``drive`` every robot has, the run's
    named random ``streams`` (a controller draws from ``brains``, ``planners`` and ``clocks``
    only) and, when the caller brings its own per-robot controllers, their ``robot_factory``."""

    scenario: Scenario
    primary_types: tuple[int, ...]
    drive: DiffDriveParams
    streams: SeedStreams
    robot_factory: RobotControllerFactory | None = None

    @property
    def n(self) -> int:
        """How many robots."""
        return len(self.primary_types)


class AllocationObserver(Protocol):
    """The allocation state a controller exposes for the run's metrics (§4.2.2.7, §6.5.3),
    read by the simulator after every tick; arrays are (n,), one entry per robot id."""

    def allocation_counts(self) -> tuple[np.ndarray, np.ndarray]:
        """Tasks each robot was allocated so far (acknowledged as a worker) and tasks it
        started to manage, both int."""
        ...

    def fitness_sums(self) -> np.ndarray:
        """Each robot's F_success − F_failure now (float; < 0: excluded from allocation), NaN
        for a robot whose planner has not stepped yet."""
        ...


class SwarmController(Protocol):
    """Every robot's controller, stepped together once per tick. ``controllers`` are the
    per-robot controllers (recorders may look into them; a test may swap one); ``observer``
    is None for a controller without task allocation."""

    controllers: list[Controller]
    observer: AllocationObserver | None

    def step(
        self, perceptions: Sequence[Perception], inboxes: Sequence[Sequence[Message]]
    ) -> Sequence[ControlOutput]:
        """One control tick: robot ``i`` gets ``perceptions[i]`` and ``inboxes[i]``; returns
        the outputs in robot order (a list, or their columns as
        :class:`~mjswarm.types.SwarmOutputs`)."""
        ...


SwarmControllerFactory = Callable[[SwarmSetup], SwarmController]

_registered: dict[str, SwarmControllerFactory | EntryPoint] = {}
_entry_points_read = False


def register(name: str, factory: SwarmControllerFactory) -> None:
    """Make ``factory`` the controller ``controller.name = name`` runs (replacing an installed
    one of that name)."""
    _read_entry_points()
    _registered[name] = factory


def registered() -> tuple[str, ...]:
    """The registered controller names, sorted."""
    _read_entry_points()
    return tuple(sorted(_registered))


def lookup(scenario: Scenario) -> SwarmControllerFactory:
    """The factory of the controller ``scenario.controller.name`` names; an unknown name is a
    ScenarioError on ``controller.name`` that lists the registered ones."""
    name = scenario.controller.name
    known = registered()
    if name not in known:
        listed = ", ".join(repr(k) for k in known) or (
            f"none (no {ENTRY_POINT_GROUP} entry points installed: pip install -e .)"
        )
        raise ScenarioError(
            scenario.source, "controller.name", f"unknown controller {name!r}; registered: {listed}"
        )
    factory = _registered[name]
    if isinstance(factory, EntryPoint):
        factory = _registered[name] = factory.load()
    return factory


def _read_entry_points() -> None:
    """Record the installed controllers (loaded only when looked up)."""
    global _entry_points_read
    if _entry_points_read:
        return
    _entry_points_read = True
    for ep in entry_points(group=ENTRY_POINT_GROUP):
        _registered.setdefault(ep.name, ep)
