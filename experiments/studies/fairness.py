"""The fairness study of thesis §6.5.1-6.5.2 (Tables 13-16): how evenly the market-based
allocation shares the tasks out. It starts from Table 11 (the embedded default scenario:
5 robots at the centre, 3 two-robot sync + 2 uncorrelated tasks at constant density, 3600 s).

``fairness`` parts: Table 16's four fitness settings in the 10.5 % obstacle field (§6.5.2), the
obstacle-free Table 11 run (§6.5.1.1: 0.020, convergence ≈ 750 s) and the 10-task dense run
(§6.5.1.3: 0.0189, ≈ 600 s). Fairness ρ = Σ max(f_i − μ, 0) of each run's per-robot task counts
(``mjswarm.allocation_metrics.fairness``); convergence is the time from which every robot's
share stays within 5 points of 20 %. Summary keys: ``tasks.per_robot_completed`` (tasks
completed per robot; the thesis's figures count tasks reached), and the completion log
(``tasks.completion_log`` or the run's ``sim.tasks.completion_log``: rows t s, robot, leaf,
root).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from experiments.registry import Experiment, Metric, Part, ReportKey, Scale
from experiments.studies.common import BEHAVIOR, DENSE, NAN, TABLE11_MAPS, completion_log
from mjswarm.allocation_metrics import convergence_time, cumulative_counts, fairness


def fairness_metric(summary: dict[str, Any], sim: Any = None) -> float:
    """ρ of ``tasks.per_robot_completed`` (§6.5.1); NaN when no task was completed."""
    counts = np.asarray(summary["tasks"]["per_robot_completed"], dtype=float)
    return fairness(counts) if counts.sum() > 0 else NAN


def max_share(summary: dict[str, Any], sim: Any = None) -> float:
    """The largest robot's share of completed tasks, % (Tables 13-15's Robot1)."""
    counts = np.asarray(summary["tasks"]["per_robot_completed"], dtype=float)
    return float(100.0 * counts.max() / counts.sum()) if counts.sum() > 0 else NAN


def min_share_of_mean(summary: dict[str, Any], sim: Any = None) -> float:
    """The smallest robot's task count / the mean count (1: every robot as busy as the mean)."""
    counts = np.asarray(summary["tasks"]["per_robot_completed"], dtype=float)
    return float(counts.min() / counts.mean()) if counts.sum() > 0 else NAN


def convergence(summary: dict[str, Any], sim: Any = None) -> float:
    """Time (s) from which every share stays within 0.05 of 1/N (§6.5.1.1); NaN if never."""
    n = len(summary["robots"])
    times = np.arange(0.0, summary["sim_time_s"] + 1e-9, 10.0)
    t = convergence_time(times, cumulative_counts(completion_log(summary, sim), n, times))
    return NAN if t is None else t


def completions(summary: dict[str, Any], sim: Any = None) -> float:
    """(Sub)tasks completed by all robots together: the sample the fairness rests on."""
    return float(np.sum(summary["tasks"]["per_robot_completed"]))


def task_rate(summary: dict[str, Any], sim: Any = None) -> float:
    """Tasks completed per robot per second (§6.5.1.1: ≈ 0.02 Hz)."""
    counts = summary["tasks"]["per_robot_completed"]
    return float(np.mean(counts)) / summary["sim_time_s"]


TEN_TASKS = (
    'tasks.specs=[{kind="sync", count=8, subtasks=[{kind="uncorrelated", count=2, execution_time=30.0}]},'
    ' {kind="uncorrelated", count=2, execution_time=30.0}]',
)
FITNESS_PARTS = {  # §6.5.2 / Table 16: obstacle-dense, Table 11 tasks
    "all_six": 'allocation.terms="all"',
    "distance_only": 'allocation.terms="distance"',
    "coverage_only": 'allocation.terms="coverage"',
    "trf_only": 'allocation.terms="target_reaching"',
}
TABLE16 = {"all_six": 0.0217, "distance_only": 0.0439, "coverage_only": 0.0293, "trf_only": 0.0847}
CONVERGENCE = {  # part → (the thesis's time to 20 % shares, s; where it says so)
    "all_six": (1000.0, "§6.5.1.2: nearly 1000 s"),
    "obstacle_free": (750.0, "§6.5.1.1: after 750 s"),
    "ten_tasks": (600.0, "§6.5.1.3: around 600 s"),
}
MAX_SHARE = {"trf_only": 27.0, "coverage_only": 22.0, "distance_only": 24.0}  # Tables 13-15, Robot1

FAIRNESS = Experiment(
    name="fairness",
    description="task allocation fairness for the fitness settings of Table 16, free and dense regions",
    section="§6.5.1-6.5.2 Table 16",
    overrides=BEHAVIOR + TABLE11_MAPS,
    parts=(
        *(Part(name, DENSE + (terms,)) for name, terms in FITNESS_PARTS.items()),
        Part("obstacle_free", ("world.obstacles.density=0.0",)),
        # the §6.5.1.3 run is left out at small scale (minutes on 2 cores)
        Part("ten_tasks", DENSE + TEN_TASKS, scales=("tiny", "full")),
    ),
    metrics=(
        Metric("fairness", fairness_metric, "", "ρ of the per-robot task counts"),
        Metric("max_share_pct", max_share, "%", "largest robot's share of tasks"),
        Metric("min_share_of_mean", min_share_of_mean, "", "smallest robot's tasks / the mean"),
        Metric("convergence_s", convergence, "s", "time to settle within 5 points of 20 %"),
        Metric("task_rate_hz", task_rate, "Hz", "tasks per robot per second"),
        Metric("completions", completions, "", "(sub)tasks completed, all robots"),
    ),
    report=(
        *(
            ReportKey(f"fairness_{p}", "fairness", where={"part": p}, thesis=v, note="Table 16")
            for p, v in TABLE16.items()
        ),
        ReportKey(
            "fairness_obstacle_free",
            "fairness",
            where={"part": "obstacle_free"},
            thesis=0.020,
            note="§6.5.1.1",
        ),
        ReportKey(
            "fairness_ten_tasks",
            "fairness",
            where={"part": "ten_tasks"},
            thesis=0.0189,
            note="§6.5.1.3",
        ),
        *(
            ReportKey(
                f"max_share_pct_{p}",
                "max_share_pct",
                where={"part": p},
                thesis=v,
                unit="%",
                note=f"Table {({'trf_only': 13, 'coverage_only': 14, 'distance_only': 15})[p]}, Robot1",
            )
            for p, v in MAX_SHARE.items()
        ),
        *(
            ReportKey(
                f"convergence_s_{p}",
                "convergence_s",
                where={"part": p},
                thesis=v,
                unit="s",
                note=note,
            )
            for p, (v, note) in CONVERGENCE.items()
        ),
        *(
            ReportKey(
                f"completions_{p}",
                "completions",
                where={"part": p},
                note="sample size of the fairness (thesis: ≈ 0.02 Hz × 5 robots × 3600 s)",
            )
            for p in (*FITNESS_PARTS, "obstacle_free", "ten_tasks")
        ),
        ReportKey(
            "task_rate_hz_obstacle_free",
            "task_rate_hz",
            where={"part": "obstacle_free"},
            thesis=0.02,
            unit="Hz",
            note="§6.5.1.1: robots execute tasks at 0.02 Hz",
        ),
    ),
    scales={
        "tiny": Scale(1, ("run.duration=1.0",)),
        "small": Scale(1, ("run.duration=1200.0",)),
        "full": Scale(10, ("run.duration=3600.0",)),
    },
)
