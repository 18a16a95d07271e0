"""Sensors: MuJoCo ray casts and terrain queries → one frozen Perception per robot per tick.

Thesis §3.1 (primary + auxiliary sensors), §5.5 (noisy range S_R = R + N(0, (0.05 R)²) per
direction, line of sight). Rays are masked to the obstacle group: rays that may hit the hfield
cost ~30× more (DESIGN.md), so line of sight over terrain is sampled on the heightfield instead.

Faults change sensors through ``SensorHealth`` (range scale, dead ray sector, noise multiplier,
disabled flags): the same code path as normal operation.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import mujoco
import numpy as np
from dm_control import mjcf
from scipy.spatial import cKDTree

from mjswarm.dynamics import RobotState
from mjswarm.scenario import SensorsConfig
from mjswarm.types import Perception, RobotDetection, TargetDetection, TaskKind
from mjswarm.world import obstacles as obstacle_lib
from mjswarm.world.arena import World
from mjswarm.world.groups import GROUP_OBSTACLE, group_mask

SENSOR_HEIGHT = 0.15  # m above the axle midpoint: where rays start
STEEP_RADIUS = 4.0  # m: environment-monitor reach (Table 1, x3 of the environment monitor)
_OBSTACLE_MASK = np.array(group_mask(GROUP_OBSTACLE), dtype=np.uint8)


def obstacle_ray_model(world: World) -> tuple[mujoco.MjModel, mujoco.MjData]:
    """A model holding only the world's obstacles and walls (the same geoms as the world's).

    ``mj_ray``/``mj_multiRay`` test every geom of a model, masked ones included, so casting the
    obstacle sensor against the full world costs more with every robot; against this static
    copy it costs the same at 5 or 1,000 robots (measured 4-45x faster, BENCHMARKS.md)."""
    root = mjcf.RootElement(model="obstacle_rays")
    if world.obstacles:
        obstacle_lib.add_to(root, world.obstacles, world.terrain.height)
    model = mujoco.MjModel.from_xml_string(root.to_xml_string(), root.get_assets())
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    return model, data


@dataclass
class SensorHealth:
    """Per-robot sensor condition, changed by faults (mjswarm.faults). Arrays are (n,).

    ``obstacle_range_scale`` multiplies ODSR; ``dead_sector`` (n, 2) is a (start, width) angle
    pair in rad, relative to the heading, whose obstacle rays return nothing (width 0 = none);
    ``noise_scale`` multiplies every Gaussian σ; ``primary_ok``/``obstacle_ok``/``robot_ok``
    disable a sensor entirely.
    """

    obstacle_range_scale: np.ndarray
    dead_sector: np.ndarray
    noise_scale: np.ndarray
    primary_ok: np.ndarray
    obstacle_ok: np.ndarray
    robot_ok: np.ndarray

    @classmethod
    def healthy(cls, n: int) -> SensorHealth:
        return cls(
            np.ones(n),
            np.zeros((n, 2)),
            np.ones(n),
            np.ones(n, bool),
            np.ones(n, bool),
            np.ones(n, bool),
        )


@dataclass(frozen=True)
class TaskSourceView:
    """What the primary sensor needs of the task sources that exist now (vectorised)."""

    positions: np.ndarray  # (k, 3)
    detections: Sequence[TargetDetection]  # one template per source (position = true position)


class Sensors:
    """All robots' sensors over one compiled world."""

    def __init__(
        self,
        world: World,
        model: mujoco.MjModel,
        data: mujoco.MjData,
        config: SensorsConfig,
        rngs: Sequence[np.random.Generator],
    ) -> None:
        self.world, self.model, self.data, self.cfg = world, model, data, config
        self.terrain = world.terrain
        self.n = len(world.robots)
        self.rngs = list(rngs)
        self.health = SensorHealth.healthy(self.n)
        self.primary_types = np.array([r.primary_type for r in world.robots])
        self.comm_units = np.array([r.comm_unit for r in world.robots])
        k = config.obstacle_rays
        self.ray_angles = np.linspace(-np.pi, np.pi, k, endpoint=False)
        self._ray_local = np.stack(
            [np.cos(self.ray_angles), np.sin(self.ray_angles), np.zeros(k)], axis=1
        )
        self._geomid = np.zeros(k, dtype=np.int32)
        self._dist = np.zeros(k)
        self._body_root = np.array([model.body(f"{r.name}/chassis").id for r in world.robots])
        self._ray_model, self._ray_data = obstacle_ray_model(world)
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

    # -- individual sensors -----------------------------------------------------------------
    def obstacle_points(self, i: int, origin: np.ndarray, xmat: np.ndarray) -> np.ndarray:
        """Obstacle-sensor hit points (k, 3) for robot i: one mj_multiRay fan in the chassis plane."""
        h = self.health
        if not h.obstacle_ok[i]:
            return np.zeros((0, 3))
        rng = self.rngs[i]
        sigma = self.cfg.noise * h.noise_scale[i]
        reach = self.cfg.odsr * h.obstacle_range_scale[i]
        vec = self._ray_local @ xmat.T  # world directions
        mujoco.mj_multiRay(
            self._ray_model,
            self._ray_data,
            origin,
            vec.reshape(-1),
            _OBSTACLE_MASK,
            1,
            -1,
            self._geomid,
            self._dist,
            None,
            len(vec),
            reach * (1 + 4 * sigma) + 1e-6,
        )
        eff = reach * (
            1.0 + sigma * rng.standard_normal(len(vec))
        )  # §5.5 noisy range per direction
        d = self._dist
        hit = (self._geomid >= 0) & (d >= 0) & (d < eff)
        start, width = h.dead_sector[i]
        if width > 0:
            rel = np.mod(self.ray_angles - start, 2 * np.pi)
            hit &= rel >= width
        if not hit.any():
            return np.zeros((0, 3))
        meas = d[hit] * (1.0 + sigma * rng.standard_normal(int(hit.sum())))
        return origin + vec[hit] * meas[:, None]

    def _segment_clear(self, p0: np.ndarray, p1: np.ndarray) -> np.ndarray:
        """(m,3),(m,3) → bool (m,): nothing (terrain or obstacle) blocks the segment."""
        if len(p0) == 0:
            return np.zeros(0, bool)
        clear = np.asarray(self.terrain.line_of_sight(p0, p1), dtype=bool)
        gid = np.zeros(1, dtype=np.int32)
        for j in np.flatnonzero(clear):
            v = p1[j] - p0[j]
            length = float(np.linalg.norm(v))
            if length < 1e-9:
                continue
            d = mujoco.mj_ray(
                self._ray_model, self._ray_data, p0[j], v / length, _OBSTACLE_MASK, 1, -1, gid
            )
            if 0 <= d < length:
                clear[j] = False
        return clear

    def targets(
        self, i: int, origin: np.ndarray, sources: TaskSourceView
    ) -> tuple[TargetDetection, ...]:
        """Task sources of robot i's type inside its noisy primary range with line of sight, and
        the sibling subtasks (any type) of the tasks they belong to."""
        if not self.health.primary_ok[i] or len(sources.positions) == 0:
            return ()
        rng = self.rngs[i]
        sigma = self.cfg.noise * self.health.noise_scale[i]
        types = np.array([s.sensor_type for s in sources.detections])
        dist = np.linalg.norm(sources.positions - origin, axis=1)
        cand = np.flatnonzero(
            (types == self.primary_types[i]) & (dist < self.cfg.psr * (1 + 4 * sigma))
        )
        if cand.size == 0:
            return ()
        eff = self.cfg.psr * (1.0 + sigma * rng.standard_normal(cand.size))
        cand = cand[dist[cand] < eff]
        if cand.size == 0:
            return ()
        clear = self._segment_clear(np.repeat(origin[None], cand.size, 0), sources.positions[cand])
        seen = cand[clear]
        if seen.size == 0:
            return ()
        # A detected source tells the robot its whole task (§4.1, §4.2.2.2: the finder splits
        # the task into subtasks and requests robots for them): sibling subtasks of any type
        # are reported too, so a manager can ask for robots with other primary sensors.
        roots = np.array([s.root_id for s in sources.detections])
        siblings = np.flatnonzero(np.isin(roots, roots[seen]))
        out = []
        for j in np.union1d(seen, siblings):
            tmpl = sources.detections[j]
            out.append(
                TargetDetection(
                    tmpl.task_id,
                    tmpl.root_id,
                    TaskKind(tmpl.kind),
                    tmpl.sensor_type,
                    tmpl.kappa,
                    tmpl.execution_time,
                    tmpl.order,
                    tmpl.ready,
                    sources.positions[j].copy(),
                    float(dist[j]),
                )
            )
        return tuple(out)

    def robots(self, origins: np.ndarray, tree: cKDTree) -> list[tuple[RobotDetection, ...]]:
        """Robot detector for all robots: neighbours within RSDSR with line of sight."""
        n = self.n
        out: list[list[RobotDetection]] = [[] for _ in range(n)]
        pairs = tree.query_pairs(self.cfg.rsdsr, output_type="ndarray")
        if len(pairs):
            clear = self._segment_clear(origins[pairs[:, 0]], origins[pairs[:, 1]])
            for a, b in pairs[clear]:
                dist = float(np.linalg.norm(origins[a] - origins[b]))
                if self.health.robot_ok[a]:
                    out[a].append(RobotDetection(int(b), origins[b].copy(), dist))
                if self.health.robot_ok[b]:
                    out[b].append(RobotDetection(int(a), origins[a].copy(), dist))
        return [tuple(sorted(o, key=lambda r: r.robot_id)) for o in out]

    def steep_points(self, origin: np.ndarray) -> np.ndarray:
        """Terrain points within STEEP_RADIUS whose slope exceeds the limit (slope detector)."""
        if self._steep_tree is None:
            return np.zeros((0, 3))
        idx = self._steep_tree.query_ball_point(origin[:2], STEEP_RADIUS)
        return self._steep[np.sort(np.asarray(idx, dtype=int))]

    # -- all together -----------------------------------------------------------------------
    def sense(self, t: float, state: RobotState, sources: TaskSourceView) -> list[Perception]:
        """One Perception per robot for time ``t`` (s). Call after mj_forward/mj_step."""
        xmat = self.data.xmat[self._body_root].reshape(-1, 3, 3)
        origins = state.position + SENSOR_HEIGHT * xmat[:, :, 2]
        normals = np.asarray(
            self.terrain.normal(state.position[:, 0], state.position[:, 1])
        ).reshape(-1, 3)
        tree = cKDTree(origins[:, :2])
        neighbours = self.robots(origins, tree)
        out = []
        for i in range(self.n):
            out.append(
                Perception(
                    robot_id=i,
                    time=t,
                    position=state.position[i],
                    yaw=float(state.yaw[i]),
                    heading=state.heading[i],
                    velocity=state.velocity[i],
                    terrain_normal=normals[i],
                    primary_type=int(self.primary_types[i]),
                    has_comm_unit=bool(self.comm_units[i]),
                    targets=self.targets(i, origins[i], sources),
                    robots=neighbours[i],
                    obstacle_points=self.obstacle_points(i, origins[i], xmat[i]),
                    steep_points=self.steep_points(state.position[i]),
                    wheel_speeds=state.wheel_speeds[i],
                    chassis_contact=bool(state.chassis_contact[i]),
                )
            )
        return out
