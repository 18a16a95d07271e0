"""Scenarios: TOML files parsed into frozen dataclasses and validated at load.

Defaults are the thesis's values (Table 11 for the embedded default scenario). Every error
names the file and the dotted key (see ``config_schema``). Dotted overrides
(``run.duration=60``) are applied to the raw table before validation, so they are checked
exactly like file content; an error an override caused names ``--set``. Every number has a
finite physical range (``scenario_limits``).
"""

from __future__ import annotations

import copy
import dataclasses
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

from mjswarm.config_schema import ScenarioError, build, rng
from mjswarm.scenario_behaviors import BehaviorsConfig, FieldOverride, MapsConfig
from mjswarm.scenario_files import read_scenario_table
from mjswarm.scenario_limits import MAX_DURATION, MAX_SEED, check_limits
from mjswarm.scenario_overrides import (
    apply_override,
    blame_overrides,
    check_depth,
    parse_override,
)
from mjswarm.scenario_robots import (
    CommsConfig,
    ControllerConfig,
    FaultSpec,
    SensorsConfig,
    SwarmConfig,
)
from mjswarm.scenario_tasks import AllocationConfig, TasksConfig, TaskSpec
from mjswarm.scenario_world import (
    BannedRegion,
    ObstaclesConfig,
    ObstacleSpec,
    TerrainConfig,
    WorldConfig,
)

# The sections are defined in mjswarm.scenario_{world,robots,tasks,behaviors}; they are
# imported from here by most of the code (and by controllers), so they are re-exported.
__all__ = [
    "AllocationConfig",
    "BannedRegion",
    "BehaviorsConfig",
    "CommsConfig",
    "ControllerConfig",
    "FaultSpec",
    "FieldOverride",
    "MapsConfig",
    "ObstacleSpec",
    "ObstaclesConfig",
    "RunConfig",
    "Scenario",
    "ScenarioError",
    "SensorsConfig",
    "SwarmConfig",
    "TaskSpec",
    "TasksConfig",
    "TerrainConfig",
    "WorldConfig",
    "default_scenario",
    "load_scenario",
    "parse_override",
    "scenario_from_dict",
]


@dataclass(frozen=True)
class RunConfig:
    """``duration`` s; ``control_hz`` control ticks per s (thesis: 10 Hz); ``physics_dt`` s;
    ``stop_on_tip``: end the run (status "tipped") as soon as a robot tips over
    (``mjswarm.tipping``) instead of reporting it and going on."""

    duration: float = field(default=3600.0, metadata=rng(gt=0, le=MAX_DURATION))
    seed: int = field(default=0, metadata=rng(ge=0, le=MAX_SEED))
    control_hz: float = field(default=10.0, metadata=rng(ge=0.1, le=1000))
    physics_dt: float = field(default=0.02, metadata=rng(ge=1e-4, le=0.1))
    dynamics: Literal["mujoco", "kinematic"] = "mujoco"
    stop_on_tip: bool = False

    def check(self) -> list[tuple[str, str]]:
        period = 1.0 / self.control_hz
        if self.physics_dt > period + 1e-12:
            return [
                (
                    "physics_dt",
                    f"expected at most the control period {period:g} s, got {self.physics_dt:g}",
                )
            ]
        ratio = period / self.physics_dt
        if ratio > 1000.5:
            return [
                (
                    "physics_dt",
                    f"expected at most 1000 physics steps per control period {period:g} s, "
                    f"got {self.physics_dt:g} s steps",
                )
            ]
        if abs(ratio - round(ratio)) > 1e-6:
            return [
                (
                    "physics_dt",
                    f"expected a divisor of the control period {period:g} s, got {self.physics_dt:g}",
                )
            ]
        return []

    @property
    def substeps(self) -> int:
        """Physics steps per control tick."""
        return max(1, round(1.0 / (self.control_hz * self.physics_dt)))


@dataclass(frozen=True)
class Scenario:
    """A whole scenario. ``source`` is the file it came from (for messages and relative paths)."""

    name: str = "scenario"
    description: str = ""
    run: RunConfig = RunConfig()
    world: WorldConfig = WorldConfig()
    swarm: SwarmConfig = SwarmConfig()
    sensors: SensorsConfig = SensorsConfig()
    controller: ControllerConfig = ControllerConfig()
    comms: CommsConfig = CommsConfig()
    tasks: TasksConfig = TasksConfig()
    allocation: AllocationConfig = AllocationConfig()
    behaviors: BehaviorsConfig = BehaviorsConfig()
    maps: MapsConfig = MapsConfig()
    faults: tuple[FaultSpec, ...] = ()
    source: str = "<default>"

    def check(self) -> list[tuple[str, str]]:
        limits = check_limits(self)
        if limits:
            return limits
        for i, f in enumerate(self.faults):
            if f.robot >= self.swarm.count:
                return [
                    (
                        f"faults[{i}].robot",
                        f"expected a robot id below swarm.count = {self.swarm.count}, got {f.robot}",
                    )
                ]
        return []


def scenario_from_dict(
    data: dict[str, Any],
    source: str,
    base_dir: Path | None = None,
    overrides: list[str] | tuple[str, ...] = (),
) -> Scenario:
    """Validate a raw table (plus ``KEY=VALUE`` overrides) into a Scenario."""
    check_depth(data, source)
    data = copy.deepcopy(data)
    data.pop("source", None)
    for text in overrides:
        key, value = parse_override(text)
        check_depth(value, "--set")
        apply_override(data, key, value)
    try:
        scenario = build(Scenario, data, "", source)
        terrain = scenario.world.terrain
        if terrain.mesh:
            try:
                path = Path(terrain.mesh).expanduser()
                if not path.is_absolute():
                    path = (base_dir or Path.cwd()) / path
                found = path.is_file()
            except (OSError, RuntimeError) as err:  # a name too long, an unknown ~user
                raise ScenarioError(source, "world.terrain.mesh", f"bad path: {err}") from None
            if not found:
                raise ScenarioError(
                    source,
                    "world.terrain.mesh",
                    f"expected an existing mesh file, got {str(path)!r}",
                )
            terrain = dataclasses.replace(terrain, mesh=str(path.resolve()))
            scenario = dataclasses.replace(
                scenario, world=dataclasses.replace(scenario.world, terrain=terrain)
            )
    except ScenarioError as err:
        raise blame_overrides(err, source, overrides) from None
    return dataclasses.replace(scenario, source=source)


def load_scenario(
    path: str | Path | None = None, overrides: list[str] | tuple[str, ...] = ()
) -> Scenario:
    """Load a scenario file (the embedded default when ``path`` is None), its ``extends``
    chain resolved (mjswarm.scenario_files)."""
    data, source, base = read_scenario_table(path)
    return scenario_from_dict(data, source, base, overrides)


def default_scenario(overrides: list[str] | tuple[str, ...] = ()) -> Scenario:
    """The embedded default scenario (thesis Table 11)."""
    return load_scenario(None, overrides)
