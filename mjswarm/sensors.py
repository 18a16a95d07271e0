"""Sensors: MuJoCo ray casts and terrain queries → the swarm's Perceptions of each tick.

Thesis §3.1 (primary + auxiliary sensors), §5.5 (noisy range S_R = R + N(0, (0.05 R)²) per
direction, line of sight). Rays are masked to the obstacle group: rays that may hit the hfield
cost ~30× more (docs/thesis-notes.md), so line of sight over terrain is sampled on the heightfield instead.

Faults change sensors through ``SensorHealth`` (range scale, dead ray sector, noise multiplier,
disabled flags): the same code path as normal operation.

Speed (same readings, bit for bit): every sensor works on all robots at once; obstacle fans
and line-of-sight rays are cast against small per-tile copies of the obstacle model, and
segments that cross no obstacle footprint need no ray (``mjswarm.obstacle_rays``,
``mjswarm.ray_tiles``); pairs and lengths are ``mjswarm.sensor_geometry``'s. Each robot's
random draws keep their order: primary-sensor ranges, then obstacle ranges, then hit noise;
they are its own generator's values, taken for all robots at once as arrays
(``mjswarm.sensor_noise``).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import mujoco
import numpy as np
from scipy.spatial import cKDTree

from mjswarm.dynamics import RobotState
from mjswarm.obstacle_rays import ObstacleRays
from mjswarm.perceptions import Perceptions
from mjswarm.ray_tiles import SEGMENT_TILE_SIZE, TILE_SIZE
from mjswarm.scenario import SensorsConfig
from mjswarm.sensor_geometry import last_axis_norms, pairs_within, row_norms
from mjswarm.sensor_noise import NormalStreams
from mjswarm.types import NO_ROBOTS, TargetDetection, TaskKind, _made
from mjswarm.world.arena import World

SENSOR_HEIGHT = 0.15  # m above the axle midpoint: where rays start
STEEP_RADIUS = 4.0  # m: environment-monitor reach (Table 1, x3 of the environment monitor)
_NOTHING = np.zeros((0, 3))  # no points sensed: shared, it has no element to write


@dataclass
class SensorHealth:
    """Per-robot sensor condition, changed by faults (mjswarm.faults). Arrays are (n,).

    ``obstacle_range_scale`` multiplies ODSR; ``dead_sector`` (n, 2) is a (start, width) angle
    pair in rad, relative to the heading, whose obstacle rays return nothing (width 0 = none);
    ``noise_scale`` multiplies every Gaussian σ; ``primary_ok``/``obstacle_ok``/``robot_ok``
    disable a sensor entirely. ``tipped`` is the tilt sensor's reading: the robot has tipped
    over (set by the simulation from ``mjswarm.tipping``). ``target_lock_ok`` is False while
    the target-lock unit cannot lock onto tasks allocated by communication (a target-lock
    fault). ``tipped`` and ``target_lock_ok`` reach the controller in its Perception.
    """

    obstacle_range_scale: np.ndarray
    dead_sector: np.ndarray
    noise_scale: np.ndarray
    primary_ok: np.ndarray
    obstacle_ok: np.ndarray
    robot_ok: np.ndarray
    tipped: np.ndarray
    target_lock_ok: np.ndarray

    @classmethod
    def healthy(cls, n: int) -> SensorHealth:
        return cls(
            np.ones(n),
            np.zeros((n, 2)),
            np.ones(n),
            np.ones(n, bool),
            np.ones(n, bool),
            np.ones(n, bool),
            np.zeros(n, bool),
            np.ones(n, bool),
        )


@dataclass(frozen=True)
class TaskSourceView:
    """What the primary sensor needs of the task sources that exist now (vectorised)."""

    positions: np.ndarray  # (k, 3)
    detections: Sequence[TargetDetection]  # one template per source (position = true position)


class Sensors:
    """All robots' sensors over one compiled world, each sensor vectorised over the robots.

    Obstacle rays are cast against the tile of the obstacle model the robot stands in
    (``mjswarm.ray_tiles``, ``tile_size`` m), and line-of-sight segments that may cross an
    obstacle footprint against the tile of their start (``segment_tile_size`` m); None casts
    against the whole obstacle model (and tests every segment). The readings are the same
    either way.
    """

    def __init__(
        self,
        world: World,
        model: mujoco.MjModel,
        data: mujoco.MjData,
        config: SensorsConfig,
        rngs: Sequence[np.random.Generator],
        *,
        tile_size: float | None = TILE_SIZE,
        segment_tile_size: float | None = SEGMENT_TILE_SIZE,
    ) -> None:
        self.world, self.model, self.data, self.cfg = world, model, data, config
        self.terrain = world.terrain
        self.n = len(world.robots)
        self.noise = NormalStreams(rngs)  # each robot's N(0, 1) draws
        self.health = SensorHealth.healthy(self.n)
        self.primary_types = np.array([r.primary_type for r in world.robots])
        self.comm_units = np.array([r.comm_unit for r in world.robots])
        k = config.obstacle_rays
        self.ray_angles = np.linspace(-np.pi, np.pi, k, endpoint=False)
        self._ray_local = np.stack(
            [np.cos(self.ray_angles), np.sin(self.ray_angles), np.zeros(k)], axis=1
        )
        self._body_root = np.array([model.body(f"{r.name}/chassis").id for r in world.robots])
        # Farthest obstacle hit that can count under nominal noise (a noisy range beyond 4σ
        # is cast against the whole model instead): what an obstacle-ray tile must hold.
        tile_reach = config.odsr * (1 + 4 * config.noise) + 1e-6
        # Longest line-of-sight segment of the primary sensor and the robot detector (a
        # longer one is tested against the whole model): what a segment tile must hold.
        segment_reach = max(config.rsdsr, config.psr * (1 + 4 * config.noise)) + 1e-6
        self.rays = ObstacleRays(world, tile_reach, segment_reach, tile_size, segment_tile_size)
        # _source_groups' cache: the sources' (sensor type, root id) list it was computed for
        self._groups_key: list[tuple[int, int]] | None = None
        self._groups_types: np.ndarray | None = None
        self._groups: tuple[np.ndarray, np.ndarray] = (
            np.zeros((self.n, 0), bool),
            np.zeros((0, 0), bool),
        )
        self._steep = self._steep_points(config.slope_limit)
        self._steep_tree = cKDTree(self._steep[:, :2]) if len(self._steep) else None

    def _steep_points(self, limit_deg: float) -> np.ndarray:
        """Terrain grid points whose slope exceeds α_s_thr (§3.2.3.7), computed once."""
        x0, y0, x1, y1 = self.terrain.region
        res = self.world.scenario.world.terrain.resolution
        xs = np.arange(x0 + res / 2, x1, res)
        ys = np.arange(y0 + res / 2, y1, res)
        gx, gy = np.meshgrid(xs, ys)
        slope = np.asarray(self.terrain.slope(gx, gy))
        sel = slope > np.radians(limit_deg)
        pts = np.stack(
            [gx[sel], gy[sel], np.asarray(self.terrain.height(gx[sel], gy[sel]))], axis=1
        )
        return pts.reshape(-1, 3)

    # -- individual sensors, all robots at once -----------------------------------------------
    def obstacle_points(
        self, origins: np.ndarray, xmat: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """Obstacle-sensor hit points of every robot in world coordinates, robot after robot:
        offsets (n + 1,) (robot ``i``'s are rows ``offsets[i]:offsets[i + 1]``) and the points
        (P, 3) m, in ray order. One fan per robot in its chassis plane (``ObstacleRays.cast``),
        from ``origins`` (n, 3) m with chassis rotations ``xmat`` (n, 3, 3). Draws, per robot whose
        sensor works, the noisy range of every ray (§5.5) and then the noisy distance of every
        hit."""
        h, n, k = self.health, self.n, len(self.ray_angles)
        vec = np.matmul(self._ray_local, xmat.transpose(0, 2, 1))  # (n, k, 3) world directions
        sigma = self.cfg.noise * h.noise_scale
        reach = self.cfg.odsr * h.obstacle_range_scale
        on = h.obstacle_ok.nonzero()[0]
        gauss = np.zeros((n, k))
        gauss[on] = self.noise.rows(on, k)
        eff = reach[:, None] * (1.0 + sigma[:, None] * gauss)  # §5.5 noisy range per direction
        geomid, dist = self.rays.cast(
            origins, vec, reach * (1 + 4 * sigma) + 1e-6, eff, h.obstacle_ok
        )
        hit = (geomid >= 0) & (dist >= 0) & (dist < eff)
        dead = (h.dead_sector[:, 1] > 0).nonzero()[0]
        if dead.size:
            start, width = h.dead_sector[dead, :1], h.dead_sector[dead, 1:]
            hit[dead] &= np.mod(self.ray_angles - start, 2 * np.pi) >= width
        counts = hit.sum(axis=1)
        offsets = np.zeros(n + 1, dtype=np.intp)
        np.cumsum(counts, out=offsets[1:])
        seen = counts.nonzero()[0]
        if seen.size == 0:
            return offsets, _NOTHING
        draws = self.noise.take(seen, counts[seen])
        meas = dist[hit] * (1.0 + sigma.repeat(counts) * draws)
        return offsets, origins.repeat(counts, axis=0) + vec[hit] * meas[:, None]

    def targets(
        self, origins: np.ndarray, sources: TaskSourceView
    ) -> list[tuple[TargetDetection, ...]]:
        """Per robot: task sources of its type inside its noisy primary range with line of
        sight, and the sibling subtasks (any type) of the tasks they belong to. Draws one noisy
        range per candidate source (within 4σ of the range) of a robot whose sensor works."""
        out: list[tuple[TargetDetection, ...]] = [()] * self.n
        if len(sources.positions) == 0:
            return out
        sigma = self.cfg.noise * self.health.noise_scale
        serves, same_task = self._source_groups(sources.detections)
        dist = last_axis_norms(sources.positions[None, :, :] - origins[:, None, :])
        near = serves & (dist < (self.cfg.psr * (1 + 4 * sigma))[:, None])
        near &= self.health.primary_ok[:, None]
        counts = near.sum(axis=1)
        rows = counts.nonzero()[0]
        if rows.size == 0:
            return out
        who, src = np.nonzero(near)  # candidates, robot by robot, in source order
        draws = self.noise.take(rows, counts[rows])
        eff = self.cfg.psr * (1.0 + sigma[who] * draws)  # §5.5 noisy range
        inside = dist[who, src] < eff
        who, src = who[inside], src[inside]
        clear = self.rays.segment_clear(
            origins[who], sources.positions[src], self.cfg.primary_los != "terrain"
        )
        seen = np.zeros(near.shape, bool)
        seen[who[clear], src[clear]] = True
        told = np.matmul(seen, same_task)  # bool: the tasks of the sources each robot sees
        for i in seen.any(axis=1).nonzero()[0].tolist():
            out[i] = self._detections(told[i], dist[i], sources)
        return out

    def _source_groups(
        self, detections: Sequence[TargetDetection]
    ) -> tuple[np.ndarray, np.ndarray]:
        """(n, k) bool: robot i's primary sensor serves source j; (k, k) bool: sources j and l
        belong to the same task. Kept (read-only) while the sources' sensor types and root ids
        are the same as last call: the simulation passes a new view every tick, mostly of the
        same sources."""
        key = [(d.sensor_type, d.root_id) for d in detections]
        if key != self._groups_key or self._groups_types is not self.primary_types:
            types = np.array([t for t, _ in key])
            roots = np.array([r for _, r in key])
            serves = types == self.primary_types[:, None]
            same_task = roots[:, None] == roots[None, :]
            serves.setflags(write=False)
            same_task.setflags(write=False)
            self._groups = serves, same_task
            self._groups_key, self._groups_types = key, self.primary_types
        return self._groups

    @staticmethod
    def _detections(
        told: np.ndarray, dist: np.ndarray, sources: TaskSourceView
    ) -> tuple[TargetDetection, ...]:
        """The detections of the sources marked in ``told`` (k,) bool, in source order, at
        ``dist`` (k,) m from the robot."""
        # A detected source tells the robot its whole task (§4.1, §4.2.2.2: the finder splits
        # the task into subtasks and requests robots for them): sibling subtasks of any type
        # are reported too, so a manager can ask for robots with other primary sensors.
        # each detection is its template's fields with this position and range, built as
        # types._made builds (without the generated dataclass __init__)
        out = []
        far = dist.tolist()
        for j in told.nonzero()[0].tolist():
            fields = dict(sources.detections[j].__dict__)
            kind = fields["kind"]
            if type(kind) is not TaskKind:
                fields["kind"] = TaskKind(kind)
            fields["position"] = sources.positions[j].copy()
            fields["distance"] = far[j]
            out.append(_made(TargetDetection, fields))
        return tuple(out)

    def robots(self, origins: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Robot detector for all robots at ``origins`` (n, 3) m: neighbours within RSDSR
        (horizontally) with line of sight, robot after robot, each robot's by id: offsets
        (n + 1,) (robot ``i``'s are entries ``offsets[i]:offsets[i + 1]``), the ids (m,) int,
        positions (m, 3) m and distances (m,) m of the robots seen."""
        n = self.n
        offsets = np.zeros(n + 1, dtype=np.intp)
        pairs = pairs_within(origins[:, :2], self.cfg.rsdsr)
        if len(pairs) == 0:
            return offsets, NO_ROBOTS.ids, NO_ROBOTS.positions, NO_ROBOTS.distances
        pairs = pairs[self.rays.segment_clear(origins[pairs[:, 0]], origins[pairs[:, 1]])]
        a, b = pairs[:, 0], pairs[:, 1]
        dist = row_norms(origins[a] - origins[b])
        ok = self.health.robot_ok
        seer = np.concatenate([a[ok[a]], b[ok[b]]])
        seen = np.concatenate([b[ok[a]], a[ok[b]]])
        dist = np.concatenate([dist[ok[a]], dist[ok[b]]])
        # Robot by robot, neighbours by id: each (seer, seen) is one pair, so the single key
        # seer·n + seen is unique and sorts in the same order as lexsort((seen, seer)), ~7×
        # faster (measured on 7,000 keys).
        order = np.argsort(seer * n + seen)
        seer, seen = seer[order], seen[order]
        np.cumsum(np.bincount(seer, minlength=n), out=offsets[1:])
        return offsets, seen, origins[seen], dist[order]

    def steep_points(self, positions: np.ndarray) -> list[np.ndarray]:
        """Per robot at ``positions`` (n, 3) m: terrain points within STEEP_RADIUS whose slope
        exceeds the limit (slope detector), in grid order."""
        if self._steep_tree is None:
            return [_NOTHING] * self.n
        near = self._steep_tree.query_ball_point(positions[:, :2], STEEP_RADIUS)
        return [self._steep[np.sort(np.asarray(idx, dtype=int))] for idx in near]

    # -- all together -----------------------------------------------------------------------
    def sense(self, t: float, state: RobotState, sources: TaskSourceView) -> Perceptions:
        """Every robot's perception for time ``t`` (s), as columns (and per-robot objects).
        Call after mj_forward/mj_step."""
        xmat = self.data.xmat[self._body_root].reshape(-1, 3, 3)
        origins = state.position + SENSOR_HEIGHT * xmat[:, :, 2]
        normals = np.asarray(
            self.terrain.normal(state.position[:, 0], state.position[:, 1])
        ).reshape(-1, 3)
        robot_offsets, robot_ids, robot_positions, robot_distances = self.robots(origins)
        targets = self.targets(origins, sources)  # each robot's draws: targets, then obstacles
        obstacle_offsets, obstacle_points = self.obstacle_points(origins, xmat)
        return Perceptions(
            time=t,
            robot_id=np.arange(self.n),
            position=state.position,
            yaw=state.yaw,
            heading=state.heading,
            velocity=state.velocity,
            terrain_normal=normals,
            wheel_speeds=state.wheel_speeds,
            primary_type=self.primary_types,
            has_comm_unit=self.comm_units.astype(bool),
            chassis_contact=state.chassis_contact.astype(bool),
            tipped=self.health.tipped.copy(),
            target_lock_ok=self.health.target_lock_ok.copy(),
            targets=targets,
            steep_points=self.steep_points(state.position),
            obstacle_offsets=obstacle_offsets,
            obstacle_points=obstacle_points,
            robot_offsets=robot_offsets,
            robot_ids=robot_ids,
            robot_positions=robot_positions,
            robot_distances=robot_distances,
        )
