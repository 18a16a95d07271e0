"""Task allocation studies of thesis §6.5: fairness (§6.5.1-6.5.2, Tables 13-16) and fault
tolerance (§6.5.3, Tables 17-23). All start from Table 11 (the embedded default scenario:
5 robots at the centre, 3 two-robot sync + 2 uncorrelated tasks at constant density, 3600 s).

``fairness`` parts: Table 16's four fitness settings in the 10.5 % obstacle field (§6.5.2), the
obstacle-free Table 11 run (§6.5.1.1: 0.020, convergence ≈ 750 s) and the 10-task dense run
(§6.5.1.3: 0.0189, ≈ 600 s). Fairness ρ = Σ max(f_i − μ, 0) of each run's per-robot task counts
(``mjswarm.allocation_metrics.fairness``); convergence is the time from which every robot's
share stays within 5 points of 20 %. Summary keys: ``tasks.per_robot_completed`` (tasks
completed per robot; the thesis's figures count tasks reached), and the completion log
(``tasks.completion_log`` or the run's ``sim.tasks.completion_log``: rows t s, robot, leaf,
root).

``faults`` parts (robot 0 is the thesis's Robot1, faulty from 1000 s to 2000 s): target
reaching (Tables 18-19: cannot lock the task it was allocated), obstacle avoidance (Tables
20-21: 33 % speed while avoiding, 10.5 % obstacles, 10 sync tasks) and physical (Tables 22-23:
10 % speed). Per run: the number of intervals in which robot 0 was excluded from allocation
(its fitness sum without distance below 0) that began during the fault, allocations it got
while excluded, when the first such exclusion began, and recovery = the end of the last one −
the fault's end (the thesis's "confidence interval": −40 s, 168 s, 910 s). Summary keys:
``robots[].excluded_intervals`` (a list of [t0, t1] s; t1 is the run's end if still excluded)
and ``robots[].allocation_times`` (s, one per allocation). Faults are the scenario's
``faults`` list (kinds ``target_lock``, ``obstacle_avoidance``, ``motor_degradation``).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from experiments.registry import Experiment, Metric, Part, ReportKey, Scale
from experiments.studies.common import BEHAVIOR, DENSE, NAN, completion_log

# -- fairness -----------------------------------------------------------------------------------


def fairness_metric(summary: dict[str, Any], sim: Any = None) -> float:
    """ρ of ``tasks.per_robot_completed`` (§6.5.1); NaN when no task was completed."""
    from mjswarm.allocation_metrics import fairness

    counts = np.asarray(summary["tasks"]["per_robot_completed"], dtype=float)
    return fairness(counts) if counts.sum() > 0 else NAN


def max_share(summary: dict[str, Any], sim: Any = None) -> float:
    """The largest robot's share of completed tasks, % (Tables 13-15's Robot1)."""
    counts = np.asarray(summary["tasks"]["per_robot_completed"], dtype=float)
    return float(100.0 * counts.max() / counts.sum()) if counts.sum() > 0 else NAN


def convergence(summary: dict[str, Any], sim: Any = None) -> float:
    """Time (s) from which every share stays within 0.05 of 1/N (§6.5.1.1); NaN if never."""
    from mjswarm.allocation_metrics import convergence_time, cumulative_counts

    n = len(summary["robots"])
    times = np.arange(0.0, summary["sim_time_s"] + 1e-9, 10.0)
    t = convergence_time(times, cumulative_counts(completion_log(summary, sim), n, times))
    return NAN if t is None else t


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
MAX_SHARE = {"trf_only": 27.0, "coverage_only": 22.0, "distance_only": 24.0}  # Tables 13-15, Robot1

FAIRNESS = Experiment(
    name="fairness",
    description="task allocation fairness for the fitness settings of Table 16, free and dense regions",
    section="§6.5.1-6.5.2 Table 16",
    overrides=BEHAVIOR,
    parts=(
        *(Part(name, DENSE + (terms,)) for name, terms in FITNESS_PARTS.items()),
        Part("obstacle_free", ("world.obstacles.density=0.0",)),
        Part("ten_tasks", DENSE + TEN_TASKS),
    ),
    metrics=(
        Metric("fairness", fairness_metric, "", "ρ of the per-robot task counts"),
        Metric("max_share_pct", max_share, "%", "largest robot's share of tasks"),
        Metric("convergence_s", convergence, "s", "time to settle within 5 points of 20 %"),
        Metric("task_rate_hz", task_rate, "Hz", "tasks per robot per second"),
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
        ReportKey(
            "convergence_s_all_six",
            "convergence_s",
            where={"part": "all_six"},
            thesis=1000.0,
            unit="s",
            note="§6.5.1.2: nearly 1000 s",
        ),
        ReportKey(
            "convergence_s_obstacle_free",
            "convergence_s",
            where={"part": "obstacle_free"},
            thesis=750.0,
            unit="s",
            note="§6.5.1.1: after 750 s",
        ),
        ReportKey(
            "convergence_s_ten_tasks",
            "convergence_s",
            where={"part": "ten_tasks"},
            thesis=600.0,
            unit="s",
            note="§6.5.1.3: around 600 s",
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
        "small": Scale(2, ("run.duration=1200.0",)),
        "full": Scale(10, ("run.duration=3600.0",)),
    },
    requires=("behavior", "tasks", "auction"),
)

# -- faults -------------------------------------------------------------------------------------

FAULT_START, FAULT_STOP = 1000.0, 2000.0  # Tables 19, 21, 23


def _fault(kind: str, magnitude: float | None = None) -> str:
    """Override: robot 0 (the thesis's Robot1) has fault ``kind`` from 1000 s to 2000 s."""
    extra = f", magnitude={magnitude}" if magnitude is not None else ""
    return f'faults=[{{robot=0, kind="{kind}", start={FAULT_START}, stop={FAULT_STOP}{extra}}}]'


def _sync(count: int) -> str:
    return f'tasks.specs=[{{kind="sync", count={count}, subtasks=[{{kind="uncorrelated", count=2, execution_time=30.0}}]}}]'


FAULT_PARTS = {
    "target_reaching": ("world.obstacles.density=0.0", _sync(3), _fault("target_lock")),
    # Table 17: 33 % of the normal speed while avoiding; the fault model decides what it scales
    "obstacle_avoidance": (*DENSE, _sync(10), _fault("obstacle_avoidance", 0.333)),
    "physical": ("world.obstacles.density=0.0", _sync(3), _fault("motor_degradation", 0.1)),
}
THESIS_FAULTS = {  # (exclusion start s, recovery s) from §6.5.3.1-6.5.3.3
    "target_reaching": (1113.0, 1960.0 - FAULT_STOP),
    "obstacle_avoidance": (1014.0, 2168.0 - FAULT_STOP),
    "physical": (1615.0, 2910.0 - FAULT_STOP),
}


def _spans(summary: dict[str, Any], robot: int = 0) -> list[tuple[float, float]]:
    """``robots[robot].excluded_intervals``: [t0, t1] s with fitness below zero."""
    return [(float(a), float(b)) for a, b in summary["robots"][robot]["excluded_intervals"]]


def _exclusions(summary: dict[str, Any], robot: int = 0) -> list[tuple[float, float]]:
    """Robot ``robot``'s exclusion intervals that began during the fault window."""
    return [(a, b) for a, b in _spans(summary, robot) if FAULT_START <= a <= FAULT_STOP]


def excluded_intervals(summary: dict[str, Any], sim: Any = None) -> float:
    return float(len(_exclusions(summary)))


def allocations_while_excluded(summary: dict[str, Any], sim: Any = None) -> float:
    """Allocations to robot 0 (``robots[0].allocation_times``) inside any of its exclusions."""
    spans = _spans(summary)
    awards = [float(t) for t in summary["robots"][0]["allocation_times"]]
    return float(sum(any(a <= t < b for a, b in spans) for t in awards))


def exclusion_start(summary: dict[str, Any], sim: Any = None) -> float:
    spans = _exclusions(summary)
    return spans[0][0] if spans else NAN


def recovery(summary: dict[str, Any], sim: Any = None) -> float:
    spans = _exclusions(summary)
    return spans[-1][1] - FAULT_STOP if spans else NAN


FAULTS = Experiment(
    name="faults",
    description="a faulty robot (1000-2000 s) is excluded from allocation and recovers",
    section="§6.5.3 Tables 17-23",
    overrides=BEHAVIOR + ('allocation.fitness="table6"',),
    parts=tuple(Part(name, over) for name, over in FAULT_PARTS.items()),
    metrics=(
        Metric(
            "excluded_intervals",
            excluded_intervals,
            "",
            "exclusions of robot 0 begun during the fault",
        ),
        Metric(
            "faulty_allocations_while_excluded",
            allocations_while_excluded,
            "",
            "allocations to robot 0 while excluded",
        ),
        Metric("exclusion_start_s", exclusion_start, "s", "when robot 0 was first excluded"),
        Metric("recovery_s", recovery, "s", "end of robot 0's last exclusion − fault end"),
    ),
    report=tuple(
        k
        for p, (start, rec) in THESIS_FAULTS.items()
        for k in (
            ReportKey(
                f"{p}.excluded_intervals",
                "excluded_intervals",
                where={"part": p},
                thesis=1.0,
                note="one marked interval without allocation",
            ),
            ReportKey(
                f"{p}.faulty_allocations_while_excluded",
                "faulty_allocations_while_excluded",
                where={"part": p},
                thesis=0.0,
                note="no task is allocated to a defective robot",
            ),
            ReportKey(
                f"{p}.exclusion_start_s",
                "exclusion_start_s",
                where={"part": p},
                thesis=start,
                unit="s",
            ),
            ReportKey(
                f"{p}.recovery_s",
                "recovery_s",
                where={"part": p},
                thesis=rec,
                unit="s",
                note="fitness back to ≥ 0, relative to the fault's end",
            ),
        )
    ),
    scales={
        "tiny": Scale(1, ("run.duration=1.0",)),
        "small": Scale(2, ("run.duration=3000.0",)),
        "full": Scale(10, ("run.duration=3600.0",)),
    },
    requires=("behavior", "tasks", "auction", "faults"),
)

EXPERIMENTS = (FAIRNESS, FAULTS)
