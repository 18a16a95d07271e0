"""The validation table as data: every thesis number of §6.2-6.5 that ``mjswarm validate``
checks, the sample of our runs it is compared with, and its tolerance, each row citing the
thesis section it reads (the kinds of row: ``experiments.validation_rows``).

Tolerances come from issue 17's "Done means" where it gives one; the others are chosen here and
say so in their source (docs/thesis-notes.md lists them). ``STUDY_SCALES`` says, per validation
scale, at which of each study's scales and with how many seeds per grid point it runs.
"""

from __future__ import annotations

from experiments.studies.coverage import TABLE7, TABLES_8_9
from experiments.studies.fairness import FITNESS_PARTS, TABLE16
from experiments.studies.fault_tolerance import THESIS_FAULTS
from experiments.validation_rows import (
    CHOSEN,
    CurveRow,
    OrderRow,
    RatioRow,
    Row,
    Sample,
    ValueRow,
    at_least,
    at_most,
    between,
    relative,
    within,
)

__all__ = ["ROWS", "STUDIES", "STUDY_SCALES", "BACKENDS"]

# -- §6.1.3, §6.2: coverage -------------------------------------------------------------------

COVERAGE_ROWS: tuple[Row, ...] = (
    *(
        ValueRow(
            f"table7.coverage_{t}s",
            "§6.1.3 Table 7",
            f"heuristic wander, coverage after {t} s",
            Sample("heuristic-coverage", f"coverage_{t}s_pct"),
            v,
            within(v, 10.0, "10 points", f"{CHOSEN}: ±10 points, the thesis gives no spread"),
            "%",
        )
        for t, v in TABLE7.items()
    ),
    *(
        ValueRow(
            f"table{8 if w == 'heuristic' else 9}.{w}_mean",
            f"§6.2 Table {8 if w == 'heuristic' else 9}",
            f"{w} wander, mean time to 95 % coverage",
            Sample("coverage-time", "coverage_time_s", {"wander": w}),
            s["mean"],
            within(s["mean"], s["std"], "1 thesis σ"),
            "s",
        )
        for w, s in TABLES_8_9.items()
    ),
    OrderRow(
        "tables8-9.adaptive_faster",
        "§6.2 Tables 8-9",
        "time to 95 % coverage: adaptive < heuristic",
        tuple(
            Sample("coverage-time", "coverage_time_s", {"wander": w}, w)
            for w in ("adaptive", "heuristic")
        ),
        (TABLES_8_9["adaptive"]["mean"], TABLES_8_9["heuristic"]["mean"]),
    ),
)

# -- §6.3: target reaching --------------------------------------------------------------------

TR = "target-reaching"
TARGET_ROWS: tuple[Row, ...] = (
    CurveRow(
        "fig67.falls_with_to_cov",
        "§6.3 Fig 67",
        "8 regular targets: time to reach all, largest TO_cov vs smallest",
        Sample(TR, "reaching_time_s", {"part": "regular8"}),
        "to_cov_s",
        "falls",
        "falls as TO_cov grows",
    ),
    CurveRow(
        "fig68.rises_with_targets",
        "§6.3 Fig 68",
        "1 robot: time to reach all, most targets vs fewest",
        Sample(TR, "reaching_time_s", {"part": "random_targets"}),
        "targets",
        "rises",
        "rises with the target count (about linearly beyond 20)",
    ),
    CurveRow(
        "fig69.falls_with_robots",
        "§6.3 Fig 69",
        "25 targets: time to reach all, most robots vs fewest",
        Sample(TR, "reaching_time_s", {"part": "robots25"}),
        "robots",
        "falls",
        "falls with the robot count (flattening beyond 10)",
    ),
    CurveRow(
        "fig70.one_robot_least_energy",
        "§6.3 Fig 70",
        "25 targets: robot count with the least team energy",
        Sample(TR, "energy_j", {"part": "robots25"}),
        "robots",
        "argmin",
        "1 robot",
        between(1, 1, f"{CHOSEN}: the thesis's statement, exactly"),
        "robots",
    ),
    ValueRow(
        "fig71.ten_robots_time",
        "§6.3 Fig 71",
        "10 robots, 25 targets: time to reach all",
        Sample(TR, "reaching_time_s", {"part": "robots25", "robots": 10}),
        150.0,
        relative(150.0, 0.25),
        "s",
    ),
    CurveRow(
        "fig72.min_at_to_cov_270_400",
        "§6.3 Fig 72",
        "5 regional targets: TO_cov with the shortest time to reach all",
        Sample(TR, "reaching_time_s", {"part": "regional5"}),
        "to_cov_s",
        "argmin",
        "300-400 s (270 ≤ TO_cov ≤ 400 recommended)",
        between(270.0, 400.0, f"{CHOSEN}: the thesis's recommended range"),
        "s",
    ),
)

# -- §6.4: communication range ----------------------------------------------------------------

CR = "comm-range"
COMM_ROWS: tuple[Row, ...] = (
    CurveRow(
        "fig74.optimum_range_15_tasks",
        "§6.4 Fig 74",
        "4 robots, 15 tasks: range with the shortest TAR",
        Sample(CR, "tar_s", {"robots": 4, "tasks": 15}),
        "range_m",
        "argmin",
        "around 50-75 m (for 10 < tasks < 30)",
        between(25.0, 100.0, f"{CHOSEN}: 50-75 m, one 25 m grid step either side"),
        "m",
    ),
    CurveRow(
        "fig74.range_helps_5_tasks",
        "§6.4 Fig 74",
        "4 robots, 5 tasks: TAR, widest range vs none",
        Sample(CR, "tar_s", {"robots": 4, "tasks": 5}),
        "range_m",
        "falls",
        "falls with range (up to 10 tasks)",
    ),
    CurveRow(
        "fig75.range_helps_5_tasks",
        "§6.4 Fig 75",
        "8 robots, 5 tasks: TAR, widest range vs none",
        Sample(CR, "tar_s", {"robots": 8, "tasks": 5}),
        "range_m",
        "falls",
        "falls with range (low task density)",
    ),
)

# -- §6.5.1-6.5.2: fairness -------------------------------------------------------------------

FA = "fairness"
FREE = {"part": "obstacle_free"}
DENSE_ALL = {"part": "all_six"}
LABELS = {
    "all_six": "all six",
    "distance_only": "distance only",
    "coverage_only": "coverage only",
    "trf_only": "target-reaching only",
}
FAIRNESS_ROWS: tuple[Row, ...] = (
    ValueRow(
        "6.5.1.1.task_rate_free",
        "§6.5.1.1",
        "free space: tasks per robot per second",
        Sample(FA, "task_rate_hz", FREE),
        0.02,
        at_least(0.016),
        "Hz",
    ),
    ValueRow(
        "6.5.1.1.fairness_free",
        "§6.5.1.1",
        "free space: fairness ρ",
        Sample(FA, "fairness", FREE),
        0.020,
        at_most(0.03),
    ),
    ValueRow(
        "6.5.1.1.convergence_free",
        "§6.5.1.1",
        "free space: convergence to 20 % shares",
        Sample(FA, "convergence_s", FREE),
        750.0,
        at_most(1.25 * 750.0, f"{CHOSEN}: thesis + 25 %"),
        "s",
    ),
    RatioRow(
        "6.5.1.2.dense_rate_vs_free",
        "§6.5.1.2",
        "dense / free task rate (same seed)",
        Sample(FA, "task_rate_hz", DENSE_ALL),
        Sample(FA, "task_rate_hz", FREE),
        None,
        at_least(0.6),
    ),
    ValueRow(
        "6.5.1.2.dense_least_busy_robot",
        "§6.5.1.2",
        "dense: smallest robot's tasks / the mean",
        Sample(FA, "min_share_of_mean", DENSE_ALL),
        None,
        at_least(0.4),
    ),
    ValueRow(
        "6.5.1.2.convergence_dense",
        "§6.5.1.2",
        "dense, all six: convergence to 20 % shares",
        Sample(FA, "convergence_s", DENSE_ALL),
        1000.0,
        at_most(1.25 * 1000.0, f"{CHOSEN}: thesis + 25 %"),
        "s",
    ),
    ValueRow(
        "table16.all_six",
        "§6.5.2 Table 16",
        "dense: fairness ρ, all six fitness functions",
        Sample(FA, "fairness", DENSE_ALL),
        TABLE16["all_six"],
        at_most(0.035),
    ),
    *(
        ValueRow(
            f"table16.{p}",
            "§6.5.2 Table 16",
            f"dense: fairness ρ, {LABELS[p]}",
            Sample(FA, "fairness", {"part": p}),
            TABLE16[p],
            relative(TABLE16[p], 0.25),
        )
        for p in FITNESS_PARTS
        if p != "all_six"
    ),
    OrderRow(
        "table16.ordering",
        "§6.5.2 Table 16",
        "dense: fairness ρ rises in this order",
        tuple(
            Sample(FA, "fairness", {"part": p}, LABELS[p])
            for p in ("all_six", "coverage_only", "distance_only", "trf_only")
        ),
        tuple(TABLE16[p] for p in ("all_six", "coverage_only", "distance_only", "trf_only")),
    ),
    ValueRow(
        "6.5.1.3.fairness_ten_tasks",
        "§6.5.1.3",
        "dense, ten tasks: fairness ρ",
        Sample(FA, "fairness", {"part": "ten_tasks"}),
        0.0189,
        at_most(0.035, f"{CHOSEN}: Table 16's all-six bound, same field"),
    ),
    ValueRow(
        "6.5.1.3.convergence_ten_tasks",
        "§6.5.1.3",
        "dense, ten tasks: convergence to 20 % shares",
        Sample(FA, "convergence_s", {"part": "ten_tasks"}),
        600.0,
        at_most(1.25 * 600.0, f"{CHOSEN}: thesis + 25 %"),
        "s",
    ),
)

# -- §6.5.3: faults ---------------------------------------------------------------------------

FT = "faults"
FAULT_SECTIONS = {
    "target_lock": "§6.5.3.1 Tables 18-19",
    "obstacle_avoidance": "§6.5.3.2 Tables 20-21",
    "motor_degradation": "§6.5.3.3 Tables 22-23",
}
FAULT_ROWS: tuple[Row, ...] = tuple(
    row
    for part, (start, rec) in THESIS_FAULTS.items()
    for row in (
        ValueRow(
            f"{part}.healthy_excluded",
            FAULT_SECTIONS[part],
            f"{part}: healthy robots' time excluded",
            Sample(FT, "healthy_excluded_pct", {"part": part}),
            0.0,
            at_most(5.0),
            "% of run",
        ),
        ValueRow(
            f"{part}.exclusion_delay",
            FAULT_SECTIONS[part],
            f"{part}: faulty robot excluded, after the fault's start",
            Sample(FT, "exclusion_delay_s", {"part": part}),
            start,
            between(0.0, 200.0),
            "s",
        ),
        ValueRow(
            f"{part}.recovery",
            FAULT_SECTIONS[part],
            f"{part}: allocatable again, after the fault's end",
            Sample(FT, "recovery_s", {"part": part}),
            rec,
            at_most(rec + 200.0),
            "s",
        ),
        ValueRow(
            f"{part}.recovered",
            FAULT_SECTIONS[part],
            f"{part}: runs whose faulty robot became allocatable again",
            Sample(FT, "recovered", {"part": part}),
            1.0,
            at_least(0.9, f"{CHOSEN}: 9 runs in 10 (the thesis's one run recovered)"),
        ),
        ValueRow(
            f"{part}.allocations_while_excluded",
            FAULT_SECTIONS[part],
            f"{part}: allocations to the faulty robot while excluded",
            Sample(FT, "faulty_allocations_while_excluded", {"part": part}),
            0.0,
            at_most(0.0, f"{CHOSEN}: none, a robot with fitness sum < 0 gets no task (§6.5.3.1)"),
        ),
    )
)

ROWS: tuple[Row, ...] = COVERAGE_ROWS + TARGET_ROWS + COMM_ROWS + FAIRNESS_ROWS + FAULT_ROWS

BACKENDS = ("kinematic", "mujoco")  # run.dynamics, the validation backend first

# in the order ``mjswarm validate`` runs them: the allocation studies (§6.5) first
STUDIES = (FA, FT, "coverage-time", "heuristic-coverage", TR, CR)

# validation scale → study → (the study's scale, seeds per grid point). Full: the thesis's
# protocols with at least 10 seeds (30 for coverage, as Tables 7-9); the communication study
# sweeps its small grid (4, 6, 8 robots × 5, 15 tasks × 0, 50, 75, 150 m), as its full grid of
# 126 points is days on 2 cores.
STUDY_SCALES: dict[str, dict[str, tuple[str, int]]] = {
    "full": {
        "heuristic-coverage": ("full", 30),
        "coverage-time": ("full", 30),
        TR: ("full", 10),
        CR: ("small", 10),
        FA: ("full", 10),
        FT: ("full", 10),
    },
    "small": {
        "heuristic-coverage": ("small", 4),
        "coverage-time": ("small", 4),
        TR: ("small", 2),
        CR: ("small", 1),
        FA: ("small", 2),
        FT: ("small", 2),
    },
    "tiny": {s: ("tiny", 1) for s in STUDIES},
}
