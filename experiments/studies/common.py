"""Metric helpers shared by the studies: numbers from summary.json and the recorded trajectory.

Every function takes ``(summary, sim)``: the run's summary.json dict and the finished
``Simulation`` (for its recorded trajectory, ``sim.trajectory_array()``: times (T,) s and poses
(T, n, 4) of x, y, z m and yaw rad). A missing summary key raises KeyError, which the runner
records as the run's error, so a study whose keys are not wired yet fails loudly.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

NAN = float("nan")

# The scenario keys every thesis study sets: the behavior-based brain (§3.2), no other change.
BEHAVIOR = ('controller.name="behavior"',)
NO_TASKS = ("tasks.specs=[]",)
NO_OBSTACLES = ("world.obstacles.density=0.0",)
DENSE = (
    "world.obstacles.density=0.105",
    "world.obstacles.seed=105",
)  # §6.5.1.2: 10.5 %, same field each run
# Table 11 lists an obstacle map timeout of 300 s (TO_obs; the default would be 1.5·TO_cov = 600 s).
TABLE11_MAPS = ("maps.obstacle_timeout=300.0",)


def robots_sum(key: str):
    """Metric: the sum of ``robots[i][key]`` over robots."""

    def fn(summary: dict[str, Any], sim: Any = None) -> float:
        return float(sum(r[key] for r in summary["robots"]))

    fn.__name__ = f"robots_sum_{key}"
    return fn


def _over_robots(key: str, reduce: Any, name: str):
    """Metric: ``reduce`` (a numpy reduction) of ``robots[i][key]`` over robots."""

    def fn(summary: dict[str, Any], sim: Any = None) -> float:
        return float(reduce([r[key] for r in summary["robots"]]))

    fn.__name__ = f"robots_{name}_{key}"
    return fn


def robots_mean(key: str):
    """Metric: the mean of ``robots[i][key]`` over robots."""
    return _over_robots(key, np.mean, "mean")


def robots_total(key: str):
    """Metric: the sum of ``robots[i][key]`` over robots."""
    return _over_robots(key, np.sum, "total")


def summary_value(*path: str):
    """Metric: ``summary[path[0]][path[1]]...`` as a float (None → NaN)."""

    def fn(summary: dict[str, Any], sim: Any = None) -> float:
        node: Any = summary
        for p in path:
            node = node[p]
        return NAN if node is None else float(node)

    fn.__name__ = "summary_" + "_".join(path)
    return fn


def first_visit_times(sim: Any, cell: float) -> np.ndarray:
    """First time (s) any robot was in each cell of a square grid of side ``cell`` m over the
    region (§6.2: a cell is covered once a robot has been in it); inf for cells never visited."""
    t, poses = sim.trajectory_array()
    size = sim.scenario.world.size
    m = max(1, math.ceil(size / cell - 1e-9))
    ij = np.clip(np.floor(poses[:, :, :2] / cell).astype(np.int64), 0, m - 1)
    flat = (ij[..., 0] * m + ij[..., 1]).ravel()
    first = np.full(m * m, np.inf)
    np.minimum.at(first, flat, np.repeat(t, poses.shape[1]))
    return first


def coverage_cell(sim: Any) -> float:
    """The coverage map's cell side, 2ρ·PSR m (§3.2.3.5, Fig 21)."""
    return 2.0 * sim.scenario.maps.rho * sim.scenario.sensors.psr


def coverage_at(time_s: float):
    """Metric: team coverage C = c_n / G (§6.2) in percent at ``time_s``."""

    def fn(summary: dict[str, Any], sim: Any) -> float:
        if summary["sim_time_s"] < time_s - 1e-9:
            return NAN
        first = first_visit_times(sim, coverage_cell(sim))
        return 100.0 * float(np.mean(first <= time_s + 1e-9))

    fn.__name__ = f"coverage_at_{time_s:g}"
    return fn


def time_to_coverage(level: float):
    """Metric: first time (s) the team coverage reaches ``level`` (0-1); NaN if never (§6.2:
    95 %)."""

    def fn(summary: dict[str, Any], sim: Any) -> float:
        first = np.sort(first_visit_times(sim, coverage_cell(sim)))
        k = math.ceil(level * len(first) - 1e-9)
        t = first[max(k, 1) - 1]
        return float(t) if np.isfinite(t) else NAN

    fn.__name__ = f"time_to_coverage_{level:g}"
    return fn


def min_robot_distance(summary: dict[str, Any], sim: Any) -> float:
    """Smallest horizontal distance (m) between any two robots over the recorded trajectory."""
    _, poses = sim.trajectory_array()
    xy = poses[:, :, :2]
    n = xy.shape[1]
    if n < 2:
        return NAN
    d = np.linalg.norm(xy[:, :, None, :] - xy[:, None, :, :], axis=-1)
    iu = np.triu_indices(n, 1)
    return float(d[:, iu[0], iu[1]].min())


def no_task_left(sim: Any) -> bool:
    """Stop rule: every deployed task is done (§6.3, §6.4: targets are not replaced)."""
    return sim.tasks.active_count == 0


def covered(level: float):
    """Stop rule: the team coverage (§6.2) has reached ``level`` (0-1)."""

    def rule(sim: Any) -> bool:
        return float(np.mean(np.isfinite(first_visit_times(sim, coverage_cell(sim))))) >= level

    rule.__name__ = f"covered_{level:g}"
    return rule


def completion_log(summary: dict[str, Any], sim: Any = None) -> list[Sequence[float]]:
    """Rows (t s, robot, leaf id, root id), one per robot per completed subtask: the summary's
    ``tasks.completion_log`` if it has one, else the run's ``sim.tasks.completion_log``."""
    tasks = summary["tasks"]
    if "completion_log" in tasks:
        return tasks["completion_log"]
    return list(sim.tasks.completion_log)


def all_tasks_done_time(summary: dict[str, Any], sim: Any = None) -> float:
    """TAR (§6.4): time (s) of the last completion when no task is left (``tasks.active`` 0);
    NaN when the run ended with tasks left."""
    tasks = summary["tasks"]
    if tasks["active"] != 0:
        return NAN
    log = completion_log(summary, sim)
    return float(max(r[0] for r in log)) if log else 0.0
