"""What a run reports to those who watch it: the ``Recorder`` protocol (Rerun, video, the run
log), the ``TickRecord`` each control tick hands them and the ``RunResult`` a run ends with.

Times in s. Plain data: importing it loads no simulator.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Protocol

if TYPE_CHECKING:
    from collections.abc import Sequence

    from mjswarm.dynamics import RobotState
    from mjswarm.sim import Simulation
    from mjswarm.types import Perception, SwarmOutputs


class Recorder(Protocol):
    """Something that watches a run (Rerun, video, metrics): called after every tick."""

    def on_start(self, sim: Simulation) -> None: ...

    def on_tick(self, sim: Simulation, tick: TickRecord) -> None: ...

    def on_end(self, sim: Simulation, result: RunResult) -> None: ...


@dataclass
class TickRecord:
    """What happened in one control tick (for recorders): the tick number, the time (s) after
    it, the robots' state then, and what they perceived and decided during it."""

    tick: int
    time: float
    state: RobotState
    perceptions: Sequence[Perception]  # the sensors' Perceptions batch
    outputs: SwarmOutputs  # every robot's ControlOutput (columns; objects made on read)


@dataclass
class RunResult:
    """Outcome of a run: status ("ok", "unstable", "interrupted", "tipped" with
    ``run.stop_on_tip``), ``reason`` when not ok,
    simulated and wall time (s), and the summary dict written to summary.json."""

    status: str
    reason: str | None
    sim_time: float
    wall_time: float
    summary: dict[str, Any] = field(default_factory=dict)
