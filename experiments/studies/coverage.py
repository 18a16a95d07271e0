"""Coverage studies of thesis §6.1.3 and §6.2: one robot wandering a target- and obstacle-free
100 × 100 m region (Table 8 conditions: 10 Hz, PSR 10 m, 2.5 m/s).

Coverage C = c_n / G (§6.2) is computed from the recorded trajectory on the coverage map's grid
(cells 2ρ·PSR = 16 m): a cell is covered once the robot has been in it. No summary key is
needed beyond ``sim_time_s``. The time-to-95 % studies stop a run once 95 % is covered.

- ``heuristic-coverage`` (Table 7): coverage % at 100, 200, 300, 400 and 900 s with heuristic
  wander only (adaptive wander inhibited).
- ``coverage-time`` (Tables 8, 9, Fig 61): time to 95 % coverage, heuristic wander alone vs
  adaptive wander with TO_cov = 200 s, 30 runs each.
- ``coverage-timeout`` (Fig 62): time to 95 % coverage against TO_cov with adaptive wander. The
  figure's curve is not in the text; Table 9 gives its TO_cov = 200 s point (500.6 s), and the
  text says the time falls as TO_cov grows and stops changing beyond about 500 s.
"""

from __future__ import annotations

from experiments.registry import Axis, Experiment, Metric, Part, ReportKey, Scale
from experiments.studies.common import (
    BEHAVIOR,
    NO_OBSTACLES,
    NO_TASKS,
    coverage_at,
    covered,
    time_to_coverage,
)

ONE_ROBOT = BEHAVIOR + NO_TASKS + NO_OBSTACLES + ("swarm.count=1",)
HEURISTIC_ONLY = ('behaviors.disabled=["adaptive_wander"]',)
TABLE7 = {100: 27.55, 200: 55.76, 300: 76.543, 400: 82.71, 900: 100.0}

HEURISTIC_COVERAGE = Experiment(
    name="heuristic-coverage",
    description="coverage % over time of one robot with heuristic wander only",
    section="§6.1.3 Table 7",
    overrides=ONE_ROBOT + HEURISTIC_ONLY,
    parts=(Part("heuristic"),),
    metrics=tuple(
        Metric(f"coverage_{t}s_pct", coverage_at(float(t)), "%", f"coverage after {t} s")
        for t in TABLE7
    ),
    report=tuple(
        ReportKey(
            f"coverage_pct.{t}",
            f"coverage_{t}s_pct",
            thesis=v,
            unit="%",
            note=f"Table 7, t = {t} s",
        )
        for t, v in TABLE7.items()
    ),
    scales={
        "tiny": Scale(1, ("run.duration=1.0",)),
        "small": Scale(4, ("run.duration=900.0",)),
        "full": Scale(30, ("run.duration=900.0",)),
    },
)

WANDER = {
    "heuristic": HEURISTIC_ONLY,
    "adaptive": ("behaviors.disabled=[]", "maps.coverage_timeout=200.0"),  # Table 9: TO_cov = 200 s
}
TABLES_8_9 = {
    "heuristic": {"mean": 704.3, "std": 242.1, "min": 452.9, "max": 1124.3},
    "adaptive": {"mean": 500.6, "std": 114.3, "min": 357.0, "max": 818.2},
}

COVERAGE_TIME = Experiment(
    name="coverage-time",
    description="time to 95 % coverage: heuristic wander vs adaptive wander (TO_cov 200 s)",
    section="§6.2 Tables 8-9",
    overrides=ONE_ROBOT,
    parts=(Part("wander", axes=(Axis("wander", tuple(WANDER), levels=WANDER),)),),
    metrics=(
        Metric(
            "coverage_time_s",
            time_to_coverage(0.95),
            "s",
            "time to 95 % coverage (NaN: not reached)",
        ),
    ),
    report=tuple(
        ReportKey(
            f"{w}_{stat}_s",
            "coverage_time_s",
            stat=stat,
            where={"wander": w},
            thesis=v,
            unit="s",
            note=f"Table {8 if w == 'heuristic' else 9}",
        )
        for w, stats in TABLES_8_9.items()
        for stat, v in stats.items()
    )
    + tuple(
        ReportKey(
            f"{w}_reached_runs",
            "coverage_time_s",
            stat="count",
            where={"wander": w},
            note="runs that reached 95 % (30 in the thesis)",
        )
        for w in WANDER
    ),
    scales={
        "tiny": Scale(1, ("run.duration=1.0",)),
        "small": Scale(4, ("run.duration=2000.0",)),
        "full": Scale(30, ("run.duration=3000.0",)),
    },
    stop_when=covered(0.95),
)

TIMEOUTS = (50.0, 100.0, 200.0, 300.0, 400.0, 500.0, 600.0, 800.0)

COVERAGE_TIMEOUT = Experiment(
    name="coverage-timeout",
    description="time to 95 % coverage against the coverage map timeout TO_cov (adaptive wander)",
    section="§6.2 Fig 62",
    overrides=ONE_ROBOT + ("behaviors.disabled=[]",),
    parts=(
        Part(
            "adaptive",
            axes=(
                Axis(
                    "to_cov_s",
                    TIMEOUTS,
                    key="maps.coverage_timeout",
                    scaled={"small": (100.0, 200.0, 400.0, 800.0), "tiny": (200.0,)},
                ),
            ),
        ),
    ),
    metrics=(
        Metric(
            "coverage_time_s",
            time_to_coverage(0.95),
            "s",
            "time to 95 % coverage (NaN: not reached)",
        ),
    ),
    report=tuple(
        ReportKey(
            f"coverage_time_s.{t:g}",
            "coverage_time_s",
            where={"to_cov_s": t},
            unit="s",
            thesis=500.6 if t == 200.0 else None,
            note="Table 9 (TO_cov 200 s)"
            if t == 200.0
            else "Fig 62: falls with TO_cov, flat beyond ~500 s",
        )
        for t in TIMEOUTS
    ),
    scales={
        "tiny": Scale(1, ("run.duration=1.0",)),
        "small": Scale(3, ("run.duration=1500.0",)),
        "full": Scale(30, ("run.duration=3000.0",)),
    },
    stop_when=covered(0.95),
)

EXPERIMENTS = (HEURISTIC_COVERAGE, COVERAGE_TIME, COVERAGE_TIMEOUT)
