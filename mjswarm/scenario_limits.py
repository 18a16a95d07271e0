"""What a scenario may ask for: the physical ranges of its keys and the budgets that keep a
run finite in time and memory.

Every number in a scenario has a finite range (``config_schema.rng``) that says what it means
physically; the constants here are those ranges' ends, and ``check_limits`` the checks that
need several keys at once (positions inside the world, the terrain's sample budget, the
wander maps' cell budget, the number of tasks placed). Errors name the dotted key.
"""

from __future__ import annotations

import math
from typing import Any

#: s, the longest simulated run: one week (a run's memory and wall time grow with it)
MAX_DURATION = 7 * 24 * 3600.0
#: m, the largest square region side: 10 km (the thesis: 100 m)
MAX_WORLD_SIZE = 10_000.0
#: m, the smallest region side a robot (0.3 m chassis) and its walls fit in
MIN_WORLD_SIZE = 5.0
#: m, the finest terrain cell (1 cm: finer than a wheel's contact patch is never needed)
MIN_RESOLUTION = 0.01
#: height samples of the terrain grid (2049 × 2049): MuJoCo's hfield and our height queries
MAX_TERRAIN_SAMPLES = 2049 * 2049
#: m, the highest and lowest terrain surface (10 km above or below z = 0)
MAX_ELEVATION = 10_000.0
#: m, the tallest obstacle or wall
MAX_OBSTACLE_HEIGHT = 100.0
#: m, the longest sensor or communication reach (beyond a 10 km region's diagonal)
MAX_RANGE = 20_000.0
#: m, the shortest sensor range (1 cm)
MIN_RANGE = 0.01
#: cells of all robots' wander maps together (coverage, target, fitness coverage, obstacle)
MAX_MAP_CELLS = 1 << 26
#: leaf (sub)tasks deployed at once, over all task specs (each one is a marker body and is
#: placed by rejection sampling)
MAX_TASKS = 1000
#: the largest primary-sensor type id
MAX_SENSOR_TYPE = 1000
#: the largest seed (TOML integers are 64-bit signed)
MAX_SEED = 2**63 - 1
#: m/s, the fastest wheel-rim speed a stuck test may name
MAX_SPEED = 100.0
#: the largest unitless field magnitude, fitness value or multiplier
MAX_MAGNITUDE = 1e6
#: degrees, the largest angle (yaw, sector) given in a scenario
MAX_ANGLE = 360.0
#: how many items a list in a scenario may hold (obstacles, positions, waypoints, faults)
MAX_ITEMS = 100_000
#: how deeply tables and lists may nest in a scenario file
MAX_DEPTH = 32
#: bytes of a scenario file
MAX_FILE_BYTES = 16 << 20


def leaf_tasks(specs: Any) -> int:
    """Leaf (sub)tasks the task specs deploy at once (a composite counts its leaves)."""
    return sum(s.count * (leaf_tasks(s.subtasks) if s.subtasks else 1) for s in specs)


def _outside(xy: Any, size: float) -> bool:
    return not all(0.0 <= float(v) <= size for v in xy)


def check_limits(sc: Any) -> list[tuple[str, str]]:
    """Checks of a whole Scenario ``sc`` that need more than one key (first error only)."""
    w = sc.world
    size = w.size
    inside = f"a point inside the region [0, {size:g}] m × [0, {size:g}] m (world.size)"
    t = w.terrain
    per_side = math.ceil(size / t.resolution - 1e-9) + 1
    if per_side * per_side > MAX_TERRAIN_SAMPLES:
        finest = size / (math.isqrt(MAX_TERRAIN_SAMPLES) - 1)
        return [
            (
                "world.terrain.resolution",
                f"expected at most {MAX_TERRAIN_SAMPLES} terrain samples: a cell of at least "
                f"{finest:.4g} m for world.size = {size:g} m, got {t.resolution:g}",
            )
        ]
    for i, item in enumerate(w.obstacles.items):
        if _outside(item.position, size):
            return [(f"world.obstacles.items[{i}].position", f"expected {inside}")]
        if max(item.size) > size:
            return [
                (
                    f"world.obstacles.items[{i}].size",
                    f"expected sides of at most world.size = {size:g} m, got {item.size}",
                )
            ]
    if w.obstacles.max_size > size:
        return [("world.obstacles.max_size", f"expected at most world.size = {size:g} m")]
    for i, xy in enumerate(sc.swarm.positions):
        if _outside(xy, size):
            return [(f"swarm.positions[{i}]", f"expected {inside}")]
    for i, xy in enumerate(sc.controller.waypoints):
        if _outside(xy, size):
            return [(f"controller.waypoints[{i}]", f"expected {inside}")]
    tasks = sc.tasks
    if tasks.region is not None and (
        _outside(tasks.region[:2], size) or _outside(tasks.region[2:], size)
    ):
        return [("tasks.region", f"expected (x0, y0, x1, y1) inside [0, {size:g}] m²")]
    for i, spec in enumerate(tasks.specs):
        for k, xy in enumerate(spec.positions):
            if _outside(xy, size):
                return [(f"tasks.specs[{i}].positions[{k}]", f"expected {inside}")]
    leaves = leaf_tasks(tasks.specs)
    if leaves > MAX_TASKS:
        return [("tasks.specs", f"expected at most {MAX_TASKS} (sub)tasks in all, got {leaves}")]
    return _check_placement(sc) or _check_maps(sc)


#: the fraction of a plane that discs placed at random without overlap may cover: random
#: placement jams at 0.547 and slows sharply before it (81 tasks 10 m apart in the default
#: region take 25× longer to place than 60: 27.6 s against 1.1 s); 0.4 keeps it quick
PLACEMENT_COVERAGE = 0.4


def _check_placement(sc: Any) -> list[tuple[str, str]]:
    """Tasks are placed at random at least ``tasks.min_separation`` m apart, each after up to
    500 candidates (mjswarm.tasks): more tasks than fit at that spacing would each run out the
    candidates. What fits: discs of diameter min_separation covering PLACEMENT_COVERAGE of the
    deployment area grown by that diameter (centres may lie on its edge)."""
    tasks = sc.tasks
    d = tasks.min_separation
    roots = sum(spec.count for spec in tasks.specs)
    if d <= 0 or roots <= 1 or tasks.deployment == "fixed":
        return []
    if tasks.deployment == "regional" and tasks.region is not None:
        x0, y0, x1, y1 = tasks.region
        w, h = x1 - x0, y1 - y0
    else:  # free points are drawn in [1, size - 1]² m
        w = h = max(sc.world.size - 2.0, 0.0)
    fit = max(1, math.floor(PLACEMENT_COVERAGE * (w + d) * (h + d) / (math.pi * d * d / 4)))
    if roots > fit:
        return [
            (
                "tasks.min_separation",
                f"expected at most {fit} tasks {d:g} m apart in the deployment area, got {roots} "
                "tasks: lower their count or tasks.min_separation",
            )
        ]
    return []


def _check_maps(sc: Any) -> list[tuple[str, str]]:
    """The wander maps (controllers/maps.py): per robot three grids of cell 2ρ·PSR and one of
    2ρ·ODSR over the region."""
    size, rho = sc.world.size, sc.maps.rho
    coverage = math.ceil(size / (2 * rho * sc.sensors.psr)) ** 2
    obstacle = math.ceil(size / (2 * rho * sc.sensors.odsr)) ** 2
    cells = sc.swarm.count * (3 * coverage + obstacle)
    if cells > MAX_MAP_CELLS:
        return [
            (
                "sensors.psr",
                f"expected at most {MAX_MAP_CELLS} wander-map cells for {sc.swarm.count} robots "
                f"(cells 2·rho·psr and 2·rho·odsr over world.size = {size:g} m), got {cells}: "
                "raise psr/odsr or lower world.size/swarm.count",
            )
        ]
    return []
