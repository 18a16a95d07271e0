"""One tick's perceptions of the swarm as columns (:class:`Perceptions`), the controllers'
input: the swarm passes read its columns; a per-robot :class:`~mjswarm.types.Perception` is
built from its row only when something reads that robot's object.

Nothing here imports mujoco. Units as :mod:`mjswarm.types`: m, s, rad, m/s, rad/s.
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field

import numpy as np

from mjswarm.types import _EMPTY3, NO_ROBOTS, Perception, RobotDetections, TargetDetection, _made

__all__ = ["Perceptions"]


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
    sequence of per-robot :class:`Perception` objects (``batch[i]``), each built from its row
    on its first read (and kept), which per-robot consumers (the planners of the robots
    stepped this tick) read.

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
    _objects: list[Perception | None] | None = field(default=None, init=False)
    _scalars: tuple[list, ...] | None = field(default=None, init=False)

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
        batch._objects = ps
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

    def sees_robot_within(self, at: np.ndarray, distance: float) -> np.ndarray:
        """(k,) bool: whether each robot of ``at`` (k,) detects a robot nearer than
        ``distance`` m."""
        counts, rows = _spans(self.robot_offsets, at)
        near = np.zeros(len(rows) + 1, dtype=np.intp)
        np.cumsum(self.robot_distances[rows] < distance, out=near[1:])
        ends = counts.cumsum()
        return near[ends] > near[ends - counts]

    def __len__(self) -> int:
        return len(self.robot_id)

    def __getitem__(self, i: int) -> Perception:  # type: ignore[override]
        """Robot ``i``'s :class:`Perception` (built from its row on its first read)."""
        objects = self._objects
        if objects is None:
            objects = self._objects = [None] * len(self.robot_id)
        p = objects[i]
        if p is None:
            p = objects[i] = self._row(range(len(objects))[i])
        return p

    def __iter__(self) -> Iterator[Perception]:
        return map(self.__getitem__, range(len(self.robot_id)))

    def _row(self, i: int) -> Perception:
        """Robot ``i``'s object: views of its rows of the columns (read-only by convention),
        its scalars from the lists of the scalar columns (made on the batch's first row)."""
        scalars = self._scalars
        if scalars is None:
            scalars = self._scalars = tuple(
                c.tolist()
                for c in (
                    self.robot_offsets,
                    self.obstacle_offsets,
                    self.robot_id,
                    self.yaw,
                    self.primary_type,
                    self.has_comm_unit,
                    self.chassis_contact,
                    self.tipped,
                    self.target_lock_ok,
                )
            )
        ro, po, ids, yaw, types, comm, contact, tipped, lock_ok = scalars
        s, e = ro[i], ro[i + 1]
        robots = (
            NO_ROBOTS
            if s == e
            else _made(
                RobotDetections,
                {
                    "ids": self.robot_ids[s:e],
                    "positions": self.robot_positions[s:e],
                    "distances": self.robot_distances[s:e],
                },
            )
        )
        s, e = po[i], po[i + 1]
        fields = {
            "robot_id": ids[i],
            "time": self.time,
            "position": self.position[i],
            "yaw": yaw[i],
            "heading": self.heading[i],
            "velocity": self.velocity[i],
            "terrain_normal": self.terrain_normal[i],
            "primary_type": types[i],
            "has_comm_unit": comm[i],
            "targets": self.targets[i],
            "robots": robots,
            "obstacle_points": self.obstacle_points[s:e] if s != e else _EMPTY3,
            "steep_points": self.steep_points[i],
            "wheel_speeds": self.wheel_speeds[i],
            "chassis_contact": contact[i],
            "tipped": tipped[i],
            "target_lock_ok": lock_ok[i],
        }
        return _made(Perception, fields)


def _offsets(parts: Sequence[np.ndarray]) -> np.ndarray:
    """Offsets (n + 1,) of ``parts`` laid end to end."""
    out = np.zeros(len(parts) + 1, dtype=np.intp)
    np.cumsum([len(x) for x in parts], out=out[1:])
    return out
