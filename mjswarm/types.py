"""Plain data shared by the simulator and the controllers.

Nothing here imports mujoco: controllers (``controllers/``) see the world only through these
frozen types. Units: metres, seconds, radians, newtons (potential-field "forces" are unitless
field magnitudes, thesis eq. 1), rad/s for wheel speeds.
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping, Sequence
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

    The sensors hand over a tick's perceptions of the whole swarm as one :class:`Perceptions`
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


def _spans(offsets: np.ndarray, at: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Rows ``offsets[i]:offsets[i + 1]`` of every robot ``i`` of ``at`` (k,): their counts
    (k,) and the rows themselves, robot after robot."""
    start = offsets[at]
    counts = offsets[at + 1] - start
    shift = start - (counts.cumsum() - counts)  # each robot's rows minus where they land
    return counts, np.arange(int(np.add.reduce(counts))) + shift.repeat(counts)


@dataclass(eq=False, repr=False, slots=True, kw_only=True)
class Perceptions(Sequence):
    """One tick's perceptions of n robots as columns, the swarm passes' input; also a
    sequence of per-robot :class:`Perception` objects (``batch[i]``, all built on the first
    read of any), which per-robot consumers (planners, environment monitor) read.

    Columns, fields of :class:`Perception` with one row per robot: ``robot_id`` (n,),
    ``position`` (n, 3) m, ``yaw`` (n,) rad, ``heading`` (n, 3), ``velocity`` (n, 3) m/s,
    ``terrain_normal`` (n, 3), ``wheel_speeds`` (n, 2) rad/s, ``primary_type`` (n,),
    ``has_comm_unit``, ``chassis_contact``, ``tipped``, ``target_lock_ok`` (n,) bool;
    ``time`` s, the tick's (all robots sense at one time). Ragged ones, robot after robot:
    robot ``i``'s obstacle points are rows ``obstacle_offsets[i]:obstacle_offsets[i + 1]``
    of ``obstacle_points`` (P, 3) m, its robot detections those of ``robot_offsets`` in
    ``robot_ids`` (m,), ``robot_positions`` (m, 3) m and ``robot_distances`` (m,) m
    (offsets (n + 1,) int); ``targets`` and ``steep_points`` (m_i, 3) m per robot (lists).
    A pass reads the rows of its robots (``at``: index arrays into the batch).
    """

    time: float
    robot_id: np.ndarray
    position: np.ndarray
    yaw: np.ndarray
    heading: np.ndarray
    velocity: np.ndarray
    terrain_normal: np.ndarray
    wheel_speeds: np.ndarray
    primary_type: np.ndarray
    has_comm_unit: np.ndarray
    chassis_contact: np.ndarray
    tipped: np.ndarray
    target_lock_ok: np.ndarray
    targets: Sequence[tuple[TargetDetection, ...]]
    steep_points: Sequence[np.ndarray]
    obstacle_offsets: np.ndarray
    obstacle_points: np.ndarray
    robot_offsets: np.ndarray
    robot_ids: np.ndarray
    robot_positions: np.ndarray
    robot_distances: np.ndarray
    _built: list[Perception] | None = field(default=None, init=False)

    @classmethod
    def of(cls, perceptions: Sequence[Perception]) -> Perceptions:
        """The batch of per-robot ``perceptions`` (at ``perceptions[0].time``), which stay its
        per-robot objects; a batch is returned as it is."""
        if isinstance(perceptions, Perceptions):
            return perceptions
        ps = list(perceptions)
        n = len(ps)
        obstacles = [np.asarray(p.obstacle_points, dtype=float).reshape(-1, 3) for p in ps]
        seen = [p.robots for p in ps]

        def rows(name: str, width: int) -> np.ndarray:
            return np.array([getattr(p, name) for p in ps], dtype=float).reshape(n, width)

        def flags(name: str) -> np.ndarray:
            return np.array([getattr(p, name) for p in ps], dtype=bool).reshape(n)

        batch = cls(
            time=ps[0].time if ps else 0.0,
            robot_id=np.array([p.robot_id for p in ps], dtype=int).reshape(n),
            position=rows("position", 3),
            yaw=np.array([p.yaw for p in ps], dtype=float).reshape(n),
            heading=rows("heading", 3),
            velocity=rows("velocity", 3),
            terrain_normal=rows("terrain_normal", 3),
            wheel_speeds=rows("wheel_speeds", 2),
            primary_type=np.array([p.primary_type for p in ps], dtype=int).reshape(n),
            has_comm_unit=flags("has_comm_unit"),
            chassis_contact=flags("chassis_contact"),
            tipped=flags("tipped"),
            target_lock_ok=flags("target_lock_ok"),
            targets=[p.targets for p in ps],
            steep_points=[p.steep_points for p in ps],
            obstacle_offsets=_offsets(obstacles),
            obstacle_points=np.concatenate([_EMPTY3, *obstacles]),
            robot_offsets=_offsets([r.ids for r in seen]),
            robot_ids=np.concatenate([np.zeros(0, dtype=int), *(r.ids for r in seen)]),
            robot_positions=np.concatenate([_EMPTY3, *(r.positions for r in seen)]),
            robot_distances=np.concatenate([np.zeros(0), *(r.distances for r in seen)]),
        )
        batch._built = ps
        return batch

    def rows(self, at: np.ndarray | None) -> np.ndarray:
        """``at`` as an index array; None: every robot, in order."""
        return np.arange(len(self.robot_id)) if at is None else at

    def obstacles(self, at: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Robots ``at``'s (k,) obstacle points: their counts (k,) and the points (P, 3) m,
        robot after robot."""
        counts, rows = _spans(self.obstacle_offsets, at)
        return counts, self.obstacle_points[rows]

    def detected(self, at: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Robots ``at``'s (k,) robot detections: their counts (k,) and the positions (m, 3)
        m of the robots detected, robot after robot."""
        counts, rows = _spans(self.robot_offsets, at)
        return counts, self.robot_positions[rows]

    def picked(self, at: np.ndarray) -> list[Perception]:
        """The per-robot objects of robots ``at`` (k,), in order."""
        objects = self._objects()
        return [objects[i] for i in at.tolist()]

    def _objects(self) -> list[Perception]:
        built = self._built
        if built is None:
            built = self._built = self._build()
        return built

    def _build(self) -> list[Perception]:
        """The per-robot objects: views of the columns' rows (read-only by convention)."""
        ro = self.robot_offsets.tolist()
        rid, rpos, rdist = self.robot_ids, self.robot_positions, self.robot_distances
        detected = [
            NO_ROBOTS
            if s == e
            else _made(
                RobotDetections,
                {"ids": rid[s:e], "positions": rpos[s:e], "distances": rdist[s:e]},
            )
            for s, e in zip(ro[:-1], ro[1:], strict=True)
        ]
        pts, po = self.obstacle_points, self.obstacle_offsets.tolist()
        ids, yaw, types = self.robot_id.tolist(), self.yaw.tolist(), self.primary_type.tolist()
        comm, contact = self.has_comm_unit.tolist(), self.chassis_contact.tolist()
        tipped, lock_ok = self.tipped.tolist(), self.target_lock_ok.tolist()
        rows = zip(
            self.position,
            self.heading,
            self.velocity,
            self.terrain_normal,
            self.wheel_speeds,
            strict=True,
        )
        t, targets, steep = self.time, self.targets, self.steep_points
        out = []
        for i, (pos, heading, velocity, normal, wheels) in enumerate(rows):
            s, e = po[i], po[i + 1]
            fields = {
                "robot_id": ids[i],
                "time": t,
                "position": pos,
                "yaw": yaw[i],
                "heading": heading,
                "velocity": velocity,
                "terrain_normal": normal,
                "primary_type": types[i],
                "has_comm_unit": comm[i],
                "targets": targets[i],
                "robots": detected[i],
                "obstacle_points": pts[s:e] if s != e else _EMPTY3,
                "steep_points": steep[i],
                "wheel_speeds": wheels,
                "chassis_contact": contact[i],
                "tipped": tipped[i],
                "target_lock_ok": lock_ok[i],
            }
            out.append(_made(Perception, fields))
        return out

    def __len__(self) -> int:
        return len(self.robot_id)

    def __getitem__(self, i: int) -> Perception:  # type: ignore[override]
        """Robot ``i``'s :class:`Perception`."""
        built = self._built
        return (self._objects() if built is None else built)[i]

    def __iter__(self) -> Iterator[Perception]:
        return iter(self._objects())


def _offsets(parts: Sequence[np.ndarray]) -> np.ndarray:
    """Offsets (n + 1,) of ``parts`` laid end to end."""
    out = np.zeros(len(parts) + 1, dtype=np.intp)
    np.cumsum([len(x) for x in parts], out=out[1:])
    return out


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
