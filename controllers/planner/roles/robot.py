"""One robot's side of the market (§4.2.2): who it is, its own clock, its fitness, what it
sees and sends this tick, and its :class:`~controllers.planner.roles.state.AuctionState`.

The role modules are functions of an :class:`AuctionRobot`; this module holds only what they
all share: sending (every packet and message gets the next number of the robot's counter),
clock conversion, the right to take part in allocation, and the way back to free.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from controllers.planner.fitness import FitnessRow, SwarmFitness
from controllers.planner.fitness_functions import PRESETS
from controllers.planner.roles.state import AuctionState, released
from mjswarm.messages import Message, Packet, make_message
from mjswarm.perceptions import Perceptions
from mjswarm.scenario import AllocationConfig
from mjswarm.types import PlannerOutput, TargetDetection

__all__ = [
    "AuctionRobot",
    "EPS",
    "SILENCE_REPORTS",
    "draw_clock_offsets",
    "dist",
    "swarm_fitness",
]

EPS = 1e-6  # s: clock comparisons tolerate float round-off of summed ticks
SILENCE_REPORTS = 5  # a worker unheard for this many report periods is lost; an orphan gives up


def draw_clock_offsets(config: AllocationConfig, n: int, rng: np.random.Generator) -> np.ndarray:
    """Per-robot clock offsets (s), uniform in ±``clock_offset_spread``."""
    s = config.clock_offset_spread
    return rng.uniform(-s, s, n) if s > 0 else np.zeros(n)


def swarm_fitness(config: AllocationConfig, robots: int) -> SwarmFitness:
    """The fitness (§4.2.2.7) of ``robots`` robots under ``config`` (its preset, enabled terms
    and obstacle clear time), one row each."""
    return SwarmFitness(PRESETS[config.fitness], robots, config.terms, config.avoidance_clear_time)


def dist(a: Sequence[float] | np.ndarray, b: Sequence[float] | np.ndarray) -> float:
    """Euclidean distance (m) between two points (sequences or arrays of floats)."""
    return math.dist(_floats(a), _floats(b))


def _floats(x: Sequence[float] | np.ndarray) -> Sequence[float]:
    """A point's coordinates for :func:`math.dist` (an array's as plain floats, the same
    values, several times cheaper to read than its elements one by one)."""
    return x.tolist() if isinstance(x, np.ndarray) else x


class AuctionRobot:
    """One robot in the auction. ``robot_id`` and ``primary_type`` identify it;
    ``clock_offset`` s is added to the simulation time to give its own clock;
    ``communication_range`` m is what its TRPs advertise; a target-lock fault arrives as
    ``Perception.target_lock_ok``; ``fitness`` is its row of the swarm's fitness (by default
    a swarm of its own, n = 1), updated before each step (:meth:`TaskAllocator.observe`, or
    for the whole swarm at once). ``stats`` counts tasks managed, allocated (acknowledged as worker),
    executed, responses sent and releases received.

    Per tick (set by the allocator, :func:`~controllers.planner.auction.step_all`): ``now``
    (own clock, s) and ``perceived``, the swarm's perceptions and the robot's row there (read
    through :attr:`position` and :meth:`sensed`, no per-robot object); on the ticks it is stepped (it has
    something to do), ``targets`` the sensed (sub)tasks by id and ``out`` the messages sent so
    far.
    """

    def __init__(
        self,
        robot_id: int,
        primary_type: int,
        config: AllocationConfig,
        rng: np.random.Generator,
        clock_offset: float = 0.0,
        *,
        communication_range: float = math.inf,
        fitness: FitnessRow | None = None,
    ) -> None:
        self.robot_id = robot_id
        self.primary_type = primary_type
        self.config = config
        self.rng = rng
        self.clock_offset = clock_offset
        self.communication_range = communication_range
        self.fitness = fitness if fitness is not None else swarm_fitness(config, 1).row(0)
        self.stats = {"managed": 0, "allocated": 0, "executed": 0, "responses": 0, "released": 0}
        self.auction = AuctionState()
        self.counter = 0
        self.now = 0.0
        self.perceived: tuple[Perceptions, int] | None = None
        self.targets: dict[int, TargetDetection] = {}
        self.out: list[Message] = []
        # the last "free" output that sent nothing, and the fitness terms dict it logs
        self.idle: tuple[dict[str, float], PlannerOutput] | None = None

    @property
    def position(self) -> np.ndarray:
        """This tick's position (3,) m: the robot's row of the batch's column (no object)."""
        batch, i = self.perceived
        return batch.position[i]

    def sensed(self, column: str) -> bool:
        """This tick's value of one of the batch's per-robot flags (``has_comm_unit``,
        ``tipped``, ``target_lock_ok``), read from its column."""
        batch, i = self.perceived
        return getattr(batch, column).item(i)

    @property
    def can_allocate(self) -> bool:
        """May take part in task allocation: has a comm unit, F_success − F_failure ≥ 0 and has
        not tipped over (a physical fault, §6.5.3.3)."""
        batch, i = self.perceived
        return batch.has_comm_unit.item(i) and not batch.tipped.item(i) and self.fitness.net >= 0.0

    def send(self, packet: Packet, to: int | None = None) -> None:
        """Queue ``packet`` for this tick: explicit to robot ``to``, or broadcast."""
        self.counter += 1
        self.out.append(make_message(packet, self.robot_id, self.counter, to))

    def next_id(self) -> int:
        """A packet id unique over the swarm."""
        self.counter += 1
        return self.robot_id * 1_000_000 + self.counter

    def local(self, peer: int, peer_time: float) -> float:
        """A peer's clock reading converted to this robot's clock (s)."""
        return peer_time - self.auction.market.sync.get(peer, 0.0)

    def go_free(self, avoid_root: int | None = None) -> None:
        """Back to free; with ``avoid_root``, that task is avoided for ``avoid_time`` s."""
        released(self.auction, self.now + self.config.avoid_time, avoid_root)
