"""Build the MJCF world of a scenario with ``dm_control.mjcf``: terrain hfield, obstacles and
walls, robots (each in its own name scope) and task-source markers (mocap, non-colliding).
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass

import mujoco
import numpy as np
from dm_control import mjcf

from mjswarm.progress import slow_note
from mjswarm.robot import CHASSIS_RADIUS, RobotSpec, attach_robots
from mjswarm.robot_limits import robot_slope_limits
from mjswarm.scenario import Scenario, ScenarioError
from mjswarm.scenario_limits import MAX_ELEVATION
from mjswarm.seeding import SeedStreams
from mjswarm.world import obstacles as obstacle_lib
from mjswarm.world.groups import COLLIDE_NONE, GROUP_MARKER
from mjswarm.world.mesh_placement import MeshPlacement
from mjswarm.world.mesh_sampling import TerrainError
from mjswarm.world.mujoco_memory import arena_memory
from mjswarm.world.obstacle_field import generate_obstacles
from mjswarm.world.terrain import Terrain

MARKER_HIDDEN_Z = -50.0  # parked markers sit out of sight under the world


@dataclass(frozen=True)
class World:
    """A built (not yet compiled) world. ``xml`` and ``assets`` are the MJCF the
    ``dm_control.mjcf`` tree wrote; the tree itself is not kept: it is ~2,500 Python objects
    per robot, which the garbage collector then rescanned all run long (25 % of a 1,000-robot
    run's CPU time, BENCHMARKS.md)."""

    scenario: Scenario
    terrain: Terrain
    obstacles: tuple  # obstacle_lib.Primitive, walls included
    robots: tuple[RobotSpec, ...]
    xml: str
    assets: dict
    marker_count: int

    @property
    def region(self) -> tuple[float, float, float, float]:
        s = self.scenario.world.size
        return (0.0, 0.0, s, s)

    def compile(self) -> mujoco.MjModel:
        """Compile the MJCF to a MuJoCo model (saying so on stderr when it takes over 1 s); a
        world MuJoCo rejects is a ScenarioError."""
        nrow, ncol = self.terrain.heights.shape
        try:
            with slow_note(
                f"compiling the world ({len(self.robots)} robots, {nrow}×{ncol} hfield)"
            ):
                return mujoco.MjModel.from_xml_string(self.xml, self.assets)
        except ValueError as err:
            detail = " ".join(str(err).split())
            raise ScenarioError(
                self.scenario.source, "world", f"MuJoCo cannot compile this world: {detail}"
            ) from None


def make_terrain(scenario: Scenario, streams: SeedStreams) -> Terrain:
    """The scenario's terrain over its region; mesh errors become ScenarioErrors."""
    cfg = scenario.world.terrain
    s = scenario.world.size
    region = (0.0, 0.0, s, s)
    if cfg.kind == "flat":
        return Terrain.flat(region, cfg.resolution)
    if cfg.kind == "hills":
        rng = (
            np.random.default_rng(cfg.seed)
            if cfg.seed is not None
            else streams.generator("terrain")
        )
        return Terrain.hills(region, cfg.resolution, cfg.height, cfg.hills, cfg.hill_radius, rng)
    placement = MeshPlacement(cfg.fit, cfg.offset, cfg.scale, cfg.z_scale, cfg.crop)
    try:
        terrain = Terrain.from_mesh(cfg.mesh, region, cfg.resolution, placement)
    except TerrainError as err:
        raise ScenarioError(scenario.source, "world.terrain.mesh", str(err)) from None
    if max(terrain.zmax, -terrain.zmin) > MAX_ELEVATION:
        raise ScenarioError(
            scenario.source,
            "world.terrain.mesh",
            f"expected a surface within ±{MAX_ELEVATION:g} m of z = 0 over the region, got z "
            f"from {terrain.zmin:g} to {terrain.zmax:g} m",
        )
    return terrain


def _check_standable(scenario: Scenario, terrain: Terrain, pts: np.ndarray, key: str) -> None:
    """Raise a ScenarioError naming ``key`` if a start in ``pts`` (n, 2) m is on a slope steeper
    than the robot can stand on (``robot_slope_limits().climb``)."""
    limit = robot_slope_limits().climb
    slope = np.degrees(np.atleast_1d(terrain.slope(pts[:, 0], pts[:, 1])))
    bad = np.flatnonzero(slope > limit)
    if bad.size:
        i = int(bad[0])
        where = f"swarm.positions[{i}]" if key == "swarm.positions" else key
        raise ScenarioError(
            scenario.source,
            where,
            f"robot {i} would start at ({pts[i, 0]:g}, {pts[i, 1]:g}) m on a {slope[i]:.1f}° "
            f"slope; the robot stands and climbs on at most {limit:.1f}° "
            "(mjswarm.robot_limits): expected start points on gentler ground",
        )


def _start_positions(
    scenario: Scenario, rng: np.random.Generator, prims: list, terrain: Terrain
) -> np.ndarray:
    """Start points (n, 2) m: fixed, a grid at the centre or uniform at random, never inside an
    obstacle nor on a slope steeper than the robot can stand on."""
    sw = scenario.swarm
    s = scenario.world.size
    n = sw.count
    if sw.start == "fixed":
        pts = np.asarray(sw.positions, dtype=float).reshape(n, 2)
        bad = np.flatnonzero((pts < 0).any(1) | (pts > s).any(1))
        if bad.size:
            raise ScenarioError(
                scenario.source,
                f"swarm.positions[{bad[0]}]",
                f"expected a point inside the region [0, {s:g}]²",
            )
        _check_standable(scenario, terrain, pts, "swarm.positions")
        return pts
    if sw.start == "center":
        cols = math.ceil(math.sqrt(n))
        rows = math.ceil(n / cols)
        ij = np.array([(k % cols, k // cols) for k in range(n)], dtype=float)
        offs = (ij - [(cols - 1) / 2, (rows - 1) / 2]) * sw.spacing
        pts = s / 2 + offs
        if (pts < 1).any() or (pts > s - 1).any():
            raise ScenarioError(
                scenario.source, "swarm.spacing", "the start grid does not fit in the region"
            )
        _check_standable(scenario, terrain, pts, "swarm.start")
        return pts
    return _random_starts(scenario, rng, prims, terrain)


START_BLOCK = 1024  # random start candidates judged at once (obstacle and slope tests)


def _random_starts(
    scenario: Scenario, rng: np.random.Generator, prims: list, terrain: Terrain
) -> np.ndarray:
    """``swarm.count`` start points (n, 2) m drawn uniformly in [1, size − 1]², each one
    obstacle-free (CHASSIS_RADIUS + 0.3 m clear), standable and at least 4 chassis radii from
    every point taken before it; at most 200 draws per robot.

    Candidates are drawn two numbers each, as one at a time would draw them, and judged in
    blocks of START_BLOCK; nearby starts are found through a grid of cells one spacing wide, so
    the cost grows with the swarm, not its square. ``rng`` is left where drawing exactly the
    candidates used would have left it."""
    n = scenario.swarm.count
    s = scenario.world.size
    draws = 200 * n
    limit = np.radians(robot_slope_limits().climb)
    gap = 4 * CHASSIS_RADIUS
    sloped = terrain.zmax > terrain.zmin
    state = rng.bit_generator.state
    cells: dict[tuple[int, int], list[int]] = {}
    pts: list[np.ndarray] = []
    used = steep = 0
    while used < draws and len(pts) < n:
        cand = rng.uniform(1.0, s - 1.0, size=(min(START_BLOCK, draws - used), 2))
        free = (
            ~obstacle_lib.occupied(prims, cand, margin=CHASSIS_RADIUS + 0.3)
            if prims
            else np.ones(len(cand), dtype=bool)
        )
        steeper = (
            np.atleast_1d(terrain.slope(cand[:, 0], cand[:, 1])) > limit
            if sloped
            else np.zeros(len(cand), dtype=bool)
        )
        for j, p in enumerate(cand):
            used += 1
            if not free[j]:
                continue
            if steeper[j]:
                steep += 1
                continue
            ci, cj = int(p[0] // gap), int(p[1] // gap)
            near = [
                k
                for di in (-1, 0, 1)
                for dj in (-1, 0, 1)
                for k in cells.get((ci + di, cj + dj), ())
            ]
            if (
                near
                and np.min(np.linalg.norm(np.asarray([pts[k] for k in near]) - p, axis=1)) < gap
            ):
                continue
            cells.setdefault((ci, cj), []).append(len(pts))
            pts.append(p)
            if len(pts) == n:
                break
    rng.bit_generator.state = state
    rng.uniform(1.0, s - 1.0, size=(used, 2))  # the draws one candidate at a time would take
    if len(pts) == n:
        return np.asarray(pts)
    why = (
        f" ({steep} of {draws} draws fell on slopes steeper than the "
        f"{np.degrees(limit):.1f}° the robot can stand on)"
        if steep
        else ""
    )
    raise ScenarioError(
        scenario.source,
        "swarm.count",
        f"cannot place {n} robots at random in the free space{why}",
    )


def _add_scenery(root: mjcf.RootElement, size: float) -> None:
    root.visual.headlight.ambient = (0.4, 0.4, 0.4)
    root.visual.headlight.diffuse = (0.5, 0.5, 0.5)
    getattr(root.visual, "global").offwidth = 1920
    getattr(root.visual, "global").offheight = 1080
    root.visual.map.zfar = 50.0
    # A sky for rendered views (video, viewer): a vertical gradient, small so it costs nothing.
    root.asset.add(
        "texture", name="sky", type="skybox", builtin="gradient",
        rgb1=(0.50, 0.68, 0.88), rgb2=(0.93, 0.95, 0.98), width=32, height=192,
    )  # fmt: skip
    root.statistic.extent = size
    root.statistic.center = (size / 2, size / 2, 0.0)
    root.worldbody.add(
        "light", name="sun", pos=(size / 2, size / 2, 3 * size), dir=(0, 0, -1), directional=True
    )


def add_markers(root: mjcf.RootElement, count: int) -> None:
    """``count`` mocap bodies ``marker{k}`` carrying a non-colliding sphere in GROUP_MARKER."""
    ct, ca = COLLIDE_NONE
    for k in range(count):
        body = root.worldbody.add(
            "body", name=f"marker{k}", mocap=True, pos=(0, 0, MARKER_HIDDEN_Z)
        )
        body.add(
            "geom",
            name=f"marker{k}",
            type="cylinder",
            size=(0.5, 0.6),
            group=GROUP_MARKER,
            contype=ct,
            conaffinity=ca,
            rgba=(0.9, 0.8, 0.1, 0.8),
            mass=0.001,
        )


def build_world(
    scenario: Scenario, streams: SeedStreams, marker_count: int = 0, terrain: Terrain | None = None
) -> World:
    """Build the scenario's world: terrain (the scenario's unless one is given), obstacles,
    walls, robots at their starts, task markers."""
    wc = scenario.world
    region = (0.0, 0.0, wc.size, wc.size)
    terrain = terrain if terrain is not None else make_terrain(scenario, streams)
    root = mjcf.RootElement(model=scenario.name)
    root.option.timestep = scenario.run.physics_dt
    root.option.integrator = "implicitfast"
    root.option.cone = "pyramidal"
    _add_scenery(root, wc.size)
    terrain.add_to(root)

    placed: list = []
    for spec in wc.obstacles.items:
        placed.extend(obstacle_lib.shape_primitives(spec))
    deploy = streams.generator("deploy")
    starts = _start_positions(scenario, deploy, placed, terrain)
    if wc.obstacles.density > 0:
        orng = (
            np.random.default_rng(wc.obstacles.seed)
            if wc.obstacles.seed is not None
            else streams.generator("obstacles")
        )
        keepout = [(float(x), float(y), wc.obstacles.clearance) for x, y in starts]
        keepout += [(p.center[0], p.center[1], max(p.half_size) + 1.5) for p in placed]
        try:
            generated = generate_obstacles(
                region,
                wc.obstacles.density,
                orng,
                wc.obstacles.min_size,
                wc.obstacles.max_size,
                wc.obstacles.height,
                keepout,
            )
        except ValueError as err:  # the density cannot be placed
            raise ScenarioError(scenario.source, "world.obstacles.density", str(err)) from None
        placed.extend(generated)
    walls = (
        obstacle_lib.boundary_walls(region, wc.obstacles.wall_height) if wc.obstacles.walls else []
    )
    prims = placed + walls
    if prims:
        obstacle_lib.add_to(root, prims, terrain.height)
    if placed:
        hit = np.flatnonzero(obstacle_lib.occupied(placed, starts, margin=CHASSIS_RADIUS))
        if hit.size:
            raise ScenarioError(
                scenario.source, "swarm", f"robot {hit[0]} starts inside an obstacle"
            )

    sw = scenario.swarm
    yaws = (
        np.full(sw.count, math.radians(sw.start_yaw))
        if sw.start_yaw is not None
        else deploy.uniform(-math.pi, math.pi, size=sw.count)
    )
    robots = tuple(
        RobotSpec(
            i,
            float(starts[i, 0]),
            float(starts[i, 1]),
            float(yaws[i]),
            sw.primary_types[i % len(sw.primary_types)],
            sw.comm_units[i % len(sw.comm_units)],
        )
        for i in range(sw.count)
    )
    scenery = len(root.worldbody.all_children())  # the robots' bodies go after these
    add_markers(root, marker_count)
    doc = ET.fromstring(root.to_xml_string())
    x, y = starts[:, 0], starts[:, 1]
    mocap = scenario.run.dynamics == "kinematic"  # jointless robots (mjswarm.robot)
    attach_robots(
        doc, robots, terrain.height(x, y), terrain.normal(x, y), sw.max_speed, scenery, mocap
    )
    bodies = 1 + sum(1 for _ in doc.iter("body"))  # the world body and every body in it
    size = doc.find("size")
    if size is None:
        size = ET.Element("size")
        doc.insert(0, size)
    size.set("memory", arena_memory(sw.count, bodies))
    ET.indent(doc)
    xml, assets = ET.tostring(doc, encoding="unicode"), root.get_assets()
    return World(scenario, terrain, tuple(prims), robots, xml, assets, marker_count)
