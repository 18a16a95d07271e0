"""Target reaching studies of thesis §6.3 (Figs 67-72), on an obstacle-free 100 × 100 m region.

Each target is an uncorrelated one-robot task (Λ = 1 s: the thesis's targets only need to be
reached); all are deployed at t = 0 and not replaced, at least PSR = 10 m apart (§6.3).
A run's target reaching time is the time from t = 0 until every target was reached (NaN when
the run ended first), and the "average target reaching time" of Figs 67-72 its mean over runs;
the mean over targets of each one's completion time is kept as ``mean_reaching_time_s``. The
energy of Figs 70-71 is the team's, summed over its robots (docs/thesis-notes.md says why
both). Parts:

- ``regular8`` (Figs 66-67): 1 robot, 8 targets on a fixed ring (Fig 66's layout is not in the
  text; ours: the 3 × 3 lattice at 20/50/80 m without its centre), against TO_cov.
- ``random_targets`` (Fig 68): 1 robot, N random targets.
- ``robots25`` (Figs 69-71): N robots at the centre, 25 random targets; also mean energy per
  robot. The text gives one point: 10 robots, about 150 s and 670 energy units (Fig 71).
- ``regional5`` (Fig 72): 1 robot, 5 random targets in the right quarter x ∈ [75, 100] m,
  against TO_cov; the text says the minimum is at TO_cov 300-400 s.

Summary keys: ``tasks.mean_time_to_complete`` (s, mean over completed tasks of completion −
spawn time), ``tasks.completed_tasks``, ``tasks.active``, the completion log,
``robots[].energy_j``.
"""

from __future__ import annotations

from typing import Any

from experiments.registry import Axis, Experiment, Metric, Part, ReportKey, Scale
from experiments.studies.common import (
    BEHAVIOR,
    NO_OBSTACLES,
    all_tasks_done_time,
    no_task_left,
    robots_mean,
    robots_total,
    summary_value,
)

RING8 = (
    (20.0, 20.0),
    (50.0, 20.0),
    (80.0, 20.0),
    (20.0, 50.0),
    (80.0, 50.0),
    (20.0, 80.0),
    (50.0, 80.0),
    (80.0, 80.0),
)


def targets(count: int | str, positions: str = "") -> str:
    """Override: ``count`` one-robot targets (Λ = 1 s), at ``positions`` (a TOML list) if given."""
    where = f", positions={positions}" if positions else ""
    return f'tasks.specs=[{{kind="uncorrelated", count={count}, execution_time=1.0{where}}}]'


def fraction_reached(summary: dict[str, Any], sim: Any = None) -> float:
    """Metric: targets reached / targets deployed (``tasks.completed_tasks``, ``tasks.active``)."""
    t = summary["tasks"]
    total = t["completed_tasks"] + t["active"]
    return t["completed_tasks"] / total if total else float("nan")


RANDOM = ('tasks.deployment="random"', "tasks.min_separation=10.0")
TIMEOUTS = (50.0, 100.0, 200.0, 270.0, 300.0, 400.0, 500.0, 600.0, 800.0)
SMALL_TIMEOUTS = (100.0, 300.0, 600.0)
ring = "[" + ", ".join(f"[{x}, {y}]" for x, y in RING8) + "]"

PARTS = (
    Part(
        "regular8",
        ("swarm.count=1", 'tasks.deployment="fixed"', "tasks.min_separation=0.0", targets(8, ring)),
        (
            Axis(
                "to_cov_s",
                TIMEOUTS,
                key="maps.coverage_timeout",
                scaled={"small": SMALL_TIMEOUTS, "tiny": (400.0,)},
            ),
        ),
    ),
    Part(
        "random_targets",
        ("swarm.count=1",) + RANDOM,
        (
            Axis(
                "targets",
                (5, 10, 15, 20, 25, 30, 35, 40, 50),
                template=targets("{v}"),
                scaled={"small": (5, 20, 40), "tiny": (5,)},
            ),
        ),
    ),
    Part(
        "robots25",
        RANDOM + (targets(25),),
        (
            Axis(
                "robots",
                (1, 2, 4, 6, 8, 10, 12, 15, 20),
                key="swarm.count",
                scaled={"small": (1, 4, 10), "tiny": (2,)},
            ),
        ),
    ),
    Part(
        "regional5",
        (
            "swarm.count=1",
            'tasks.deployment="regional"',
            "tasks.region=[75.0, 0.0, 100.0, 100.0]",
            "tasks.min_separation=10.0",
            targets(5),
        ),
        (
            Axis(
                "to_cov_s",
                TIMEOUTS,
                key="maps.coverage_timeout",
                scaled={"small": SMALL_TIMEOUTS, "tiny": (400.0,)},
            ),
        ),
    ),
)

REPORT = tuple(
    [
        ReportKey(
            f"regular8.reaching_time_s.{t:g}",
            "reaching_time_s",
            where={"part": "regular8", "to_cov_s": t},
            unit="s",
            note="Fig 67: falls as TO_cov grows",
        )
        for t in TIMEOUTS
    ]
    + [
        ReportKey(
            f"random_targets.reaching_time_s.{n}",
            "reaching_time_s",
            where={"part": "random_targets", "targets": n},
            unit="s",
            note="Fig 68: about linear beyond 20 targets",
        )
        for n in (5, 10, 15, 20, 25, 30, 35, 40, 50)
    ]
    + [
        ReportKey(
            f"robots25.reaching_time_s.{n}",
            "reaching_time_s",
            where={"part": "robots25", "robots": n},
            unit="s",
            thesis=150.0 if n == 10 else None,
            note="Fig 71: 10 robots ≈ 150 s" if n == 10 else "Fig 69",
        )
        for n in (1, 2, 4, 6, 8, 10, 12, 15, 20)
    ]
    + [
        ReportKey(
            f"robots25.energy.{n}",
            "energy_j",
            where={"part": "robots25", "robots": n},
            unit="J",
            thesis=670.0 if n == 10 else None,
            note="Fig 71: 10 robots ≈ 670 (thesis energy units, not J)"
            if n == 10
            else "Fig 70: least for 1 robot",
        )
        for n in (1, 2, 4, 6, 8, 10, 12, 15, 20)
    ]
    + [
        ReportKey(
            f"regional5.reaching_time_s.{t:g}",
            "reaching_time_s",
            where={"part": "regional5", "to_cov_s": t},
            unit="s",
            note="Fig 72: minimum at TO_cov 300-400 s",
        )
        for t in TIMEOUTS
    ]
)

TARGET_REACHING = Experiment(
    name="target-reaching",
    description="average target reaching time against TO_cov, target count and robot count",
    section="§6.3 Figs 67-72",
    overrides=BEHAVIOR + NO_OBSTACLES,
    parts=PARTS,
    metrics=(
        Metric(
            "reaching_time_s",
            all_tasks_done_time,
            "s",
            "target reaching time: until every target was reached (NaN: some left)",
        ),
        Metric(
            "mean_reaching_time_s",
            summary_value("tasks", "mean_time_to_complete"),
            "s",
            "mean over the targets reached of each one's completion time",
        ),
        Metric("reached_fraction", fraction_reached, "", "targets reached / deployed"),
        Metric("energy_j", robots_total("energy_j"), "J", "the team's wheel energy"),
        Metric("energy_per_robot_j", robots_mean("energy_j"), "J", "mean wheel energy per robot"),
    ),
    report=REPORT,
    scales={
        "tiny": Scale(1, ("run.duration=1.0",)),
        "small": Scale(2, ("run.duration=900.0",)),
        "full": Scale(30, ("run.duration=3600.0",)),
    },
    stop_when=no_task_left,
)

EXPERIMENTS = (TARGET_REACHING,)
