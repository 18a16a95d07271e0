"""Plain data shared by the simulator and the controllers.

Nothing here imports mujoco: controllers (``controllers/``) see the world only through these
frozen types. Units: metres, seconds, radians, newtons (potential-field "forces" are unitless
field magnitudes, thesis eq. 1), rad/s for wheel speeds.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from enum import IntEnum

import numpy as np

_EMPTY3 = np.zeros((0, 3))


class TaskKind(IntEnum):
    """The four task types of thesis §4.1."""

    UNCORRELATED = 1
    CORRELATED = 2
    SYNC_CORRELATED = 3
    SEQ_CORRELATED = 4


@dataclass(frozen=True)
class TargetDetection:
    """A task source seen by the primary sensor (thesis §3.1, §5.5).

    ``task_id`` names the (sub)task a robot can lock onto; ``root_id`` the composite it belongs
    to. ``sensor_type`` is the primary-sensor type that serves it. ``kappa`` is the number of
    robots the task needs present together (1 for uncorrelated), ``execution_time`` Λ in s,
    ``order`` Q for sequential subtasks (0 when unordered). ``ready`` is False for a sequential
    subtask whose predecessor is not done yet. ``position`` is the source's world position (m)
    as measured (noisy), ``distance`` its measured range (m).
    """

    task_id: int
    root_id: int
    kind: TaskKind
    sensor_type: int
    kappa: int
    execution_time: float
    order: int
    ready: bool
    position: np.ndarray
    distance: float


@dataclass(frozen=True)
class RobotDetections:
    """The other robots the robot detector (auxiliary sensor) sees this tick, as arrays: ``ids``
    (k,) int robot ids in increasing order, ``positions`` (k, 3) m, ``distances`` (k,) m.

    One object per robot and tick, not one per detection: at 1,000 robots a robot sees ~30
    others, and building 30,000 small objects a tick cost more than all the ray casts.
    """

    ids: np.ndarray
    positions: np.ndarray
    distances: np.ndarray

    def __len__(self) -> int:
        return len(self.ids)

    @classmethod
    def of(cls, *detections: tuple[int, object, float]) -> RobotDetections:
        """From ``(robot_id, position (3,) m, distance m)`` tuples (tests, scripted robots)."""
        if not detections:
            return NO_ROBOTS
        ids, pos, dist = zip(*detections, strict=True)
        return cls(
            np.array(ids, dtype=int),
            np.array(pos, dtype=float).reshape(-1, 3),
            np.array(dist, dtype=float),
        )


NO_ROBOTS = RobotDetections(np.zeros(0, dtype=int), np.zeros((0, 3)), np.zeros(0))
"""No robot seen."""


@dataclass(frozen=True)
class Perception:
    """Everything one robot senses in one control tick; the only world input of a controller.

    ``time`` is the simulation time in s (a robot's own clock offset is applied by its planner).
    ``position`` (3,) m and ``yaw`` rad are the chassis pose; ``heading`` is the chassis forward
    unit vector in the world (3,); ``velocity`` (3,) m/s; ``terrain_normal`` the unit normal of
    the terrain triangle under the robot. ``obstacle_points`` (k, 3) are obstacle-sensor hit
    points ("obstacle particles", thesis Fig 17) in world coordinates; ``steep_points`` (m, 3)
    terrain points whose slope exceeds the slope limit (§3.2.3.7); ``robots`` the robot
    detector's readings. ``wheel_speeds`` (2,) are the
    measured left/right wheel angular velocities in rad/s. ``chassis_contact`` is True when the
    chassis touches an obstacle, wall or robot this tick (a bump sensor). ``tipped`` is True
    while the robot's tilt sensor reports it tipped over (on its side or upside down: it cannot
    drive; ``mjswarm.tipping``). ``target_lock_ok`` is the target-lock unit's health: False
    while it cannot lock onto a task allocated to the robot by communication (a target-lock
    fault, thesis Table 19; tasks the robot detected itself it still locks onto).

    The sensors hand over a tick's perceptions of the whole swarm as one
    :class:`~mjswarm.perceptions.Perceptions`
    batch (columns), whose per-robot objects these are.
    """

    robot_id: int
    time: float
    position: np.ndarray
    yaw: float
    heading: np.ndarray
    velocity: np.ndarray
    terrain_normal: np.ndarray
    primary_type: int
    has_comm_unit: bool
    targets: tuple[TargetDetection, ...] = ()
    robots: RobotDetections = NO_ROBOTS
    obstacle_points: np.ndarray = field(default_factory=lambda: _EMPTY3)
    steep_points: np.ndarray = field(default_factory=lambda: _EMPTY3)
    wheel_speeds: np.ndarray = field(default_factory=lambda: np.zeros(2))
    chassis_contact: bool = False
    tipped: bool = False
    target_lock_ok: bool = True


def _made(cls: type, fields: dict):
    """The frozen dataclass ``cls(**fields)`` (``fields``: every field, by name) without its
    generated ``__init__``, which sets each field through ``object.__setattr__`` (~3 µs for a
    Perception, about half of what building one cost): the per-robot objects of a batch."""
    obj = object.__new__(cls)
    object.__setattr__(obj, "__dict__", fields)
    return obj


@dataclass(frozen=True)
class DiffDriveParams:
    """The differential drive as the low-level controller (``controllers.lowlevel``) sees it,
    built by the simulator from the robot model (``mjswarm.robot.drive_params``).

    Wheel radius and track width in m, speed limit m/s, turn-rate limit rad/s, and the
    controller gains: ``heading_gain`` (rad/s per rad of heading error) and
    ``full_speed_force`` (field magnitude that commands ``max_speed``); ``speed_hold_gain``
    (m/s of forward-speed command taken off per m/s of measured speed over ``max_speed``)."""

    wheel_radius: float = 0.1
    track_width: float = 0.5
    max_speed: float = 2.5
    max_turn_rate: float = 3.0
    heading_gain: float = 4.0
    full_speed_force: float = 20.0
    speed_hold_gain: float = 4.0

    @property
    def max_wheel_speed(self) -> float:
        """Wheel angular speed (rad/s) that gives ``max_speed`` on a straight line."""
        return self.max_speed / self.wheel_radius


@dataclass(frozen=True)
class WheelCommand:
    """Commanded wheel angular velocities in rad/s (positive drives the robot forward)."""

    left: float
    right: float


@dataclass(frozen=True)
class ControlOutput:
    """What a controller returns each tick.

    ``wheels`` drive the robot; ``outbox`` holds messages to send (see ``mjswarm.messages``);
    ``force`` (3,) is the final potential-field force; ``behavior_forces`` the force of each
    active behavior by name; ``activity`` behavior/evaluator activity (name → value) for logs;
    ``engaged_task`` the (sub)task id the robot is working on while at it (None when free);
    ``role`` is "free", "manager" or "worker"; ``fitness`` the planner's fitness terms
    (name → value) this tick.
    """

    wheels: WheelCommand
    outbox: tuple = ()
    force: np.ndarray = field(default_factory=lambda: np.zeros(3))
    behavior_forces: Mapping[str, np.ndarray] = field(default_factory=dict)
    activity: Mapping[str, float] = field(default_factory=dict)
    engaged_task: int | None = None
    role: str = "free"
    fitness: dict[str, float] = field(default_factory=dict)


def control_output(
    wheels: WheelCommand,
    outbox: tuple,
    force: np.ndarray,
    behavior_forces: Mapping[str, np.ndarray],
    activity: Mapping[str, float],
    engaged_task: int | None,
    role: str,
    fitness: dict[str, float],
) -> ControlOutput:
    """The :class:`ControlOutput` of these fields (every one, in its order; units as there),
    built as :func:`_made` builds, without the generated ``__init__`` (~1 µs of a swarm
    tick's output, per robot)."""
    return _made(
        ControlOutput,
        {
            "wheels": wheels,
            "outbox": outbox,
            "force": force,
            "behavior_forces": behavior_forces,
            "activity": activity,
            "engaged_task": engaged_task,
            "role": role,
            "fitness": fitness,
        },
    )


class SwarmOutputs(Sequence):
    """Every robot's :class:`ControlOutput` of a tick, as the columns the simulator reads:
    ``wheels`` (n, 2) rad/s (left, right), ``outboxes`` (n tuples of messages) and ``engaged``
    (n: the (sub)task id each is working on, or None). Robot ``i``'s object, which the
    recorders read, is made by ``make(i)`` on its first read. A controller may return one
    (the swarm brain does: no per-robot object on a tick nobody records) or a plain list of
    :class:`ControlOutput` (:meth:`of` makes the columns)."""

    __slots__ = ("wheels", "outboxes", "engaged", "_make", "_objects")

    def __init__(
        self,
        wheels: np.ndarray,
        outboxes: list[tuple],
        engaged: list[int | None],
        make: Callable[[int], ControlOutput],
    ) -> None:
        self.wheels, self.outboxes, self.engaged, self._make = wheels, outboxes, engaged, make
        self._objects: list[ControlOutput | None] = [None] * len(outboxes)

    @classmethod
    def of(cls, outputs: Sequence[ControlOutput]) -> SwarmOutputs:
        """``outputs`` as columns (itself if it is one already)."""
        if isinstance(outputs, SwarmOutputs):
            return outputs
        outs = list(outputs)
        wheels = np.array([(o.wheels.left, o.wheels.right) for o in outs], dtype=float)
        made = cls(
            wheels.reshape(-1, 2),
            [o.outbox for o in outs],
            [o.engaged_task for o in outs],
            outs.__getitem__,
        )
        made._objects = outs
        return made

    def __len__(self) -> int:
        return len(self.outboxes)

    def __getitem__(self, i: int) -> ControlOutput:  # type: ignore[override]
        objects = self._objects
        o = objects[i]
        if o is None:
            o = objects[i] = self._make(range(len(objects))[i])
        return o

    def __iter__(self) -> Iterator[ControlOutput]:
        return map(self.__getitem__, range(len(self.outboxes)))


@dataclass(frozen=True)
class PlannerOutput:
    """What a robot's task planner (auction, §4.2) tells its behaviors each tick.

    ``goal`` (3,) m is where the robot should go, or None; ``goal_kind`` says which behavior
    pursues it: "target" (target reaching, a task this robot detected and locked onto) or
    "communication" (communication behavior, a task allocated to it by auction, §3.2.3.6).
    ``hold`` is True while the robot is at a task and must stay (executing or waiting for
    partners). ``engaged_task`` is the (sub)task id it is executing or waiting at.
    ``role`` is "free", "manager" or "worker"; ``fitness`` the fitness terms (name → value)
    of this tick, for logs.
    """

    outbox: tuple = ()
    goal: np.ndarray | None = None
    goal_kind: str | None = None
    hold: bool = False
    engaged_task: int | None = None
    role: str = "free"
    fitness: dict[str, float] = field(default_factory=dict)
