"""The fault-tolerance study of thesis §6.5.3 (Tables 17-23): a faulty robot is excluded from
allocation while its fault lasts and recovers after. It starts from Table 11 (the embedded
default scenario: 5 robots at the centre, 3 two-robot sync + 2 uncorrelated tasks at constant
density, 3600 s).

``faults`` parts (robot 0 is the thesis's Robot1, faulty from 1000 s to 2000 s; from 400 s to
1400 s at small scale, to save time), each run from its scenario file: ``target_lock`` (scenarios/fault_target_lock.toml, Tables 18-19: it cannot
lock the tasks allocated to it), ``obstacle_avoidance`` (fault_obstacle_avoidance.toml, Tables
20-21: its obstacle sensor loses range and a sector, 10.5 % obstacles, 10 sync tasks) and
``motor_degradation`` (fault_motor_degradation.toml, Tables 22-23: wheel motors at 10 %). Per
run: the number of intervals in which robot 0 was excluded from allocation (its fitness sum
without distance below 0) that overlap the fault, allocations it got while excluded, when
the first such exclusion began after the fault's start (thesis: 113 s, 14 s, 615 s), recovery =
the end of the last one − the fault's end (the thesis's "confidence interval": −40 s, 168 s,
910 s), the share of the fault window it was excluded, and, as a control, the share of the run
the healthy robots were excluded. Summary keys: ``faults`` (the windows),
``robots[].excluded_intervals`` (a list of [t0, t1] s; t1 is the run's end if still excluded)
and ``robots[].allocation_times`` (s, one per allocation).
"""

from __future__ import annotations

import math
import tomllib
from typing import Any

import numpy as np

from experiments.registry import Experiment, Metric, Part, ReportKey, Scale, toml_value
from experiments.studies.common import BEHAVIOR, NAN, TABLE11_MAPS
from mjswarm.paths import ROOT

FAULT_PARTS = {  # part → its scenario file (Tables 18, 20, 22; the fault window 1000-2000 s)
    "target_lock": "scenarios/fault_target_lock.toml",
    "obstacle_avoidance": "scenarios/fault_obstacle_avoidance.toml",
    "motor_degradation": "scenarios/fault_motor_degradation.toml",
}
THESIS_FAULTS = {  # (exclusion start − fault start, recovery) s, §6.5.3.1-6.5.3.3 (1000-2000 s)
    "target_lock": (1113.0 - 1000.0, 1960.0 - 2000.0),
    "obstacle_avoidance": (1014.0 - 1000.0, 2168.0 - 2000.0),
    "motor_degradation": (1615.0 - 1000.0, 2910.0 - 2000.0),
}
# At small scale the fault window starts at 400 s instead of 1000 s (same 1000 s length) and the
# run lasts 2400 s: the fitness functions settle within a few hundred seconds, and the slowest
# recovery of the thesis (910 s) still fits. Tiny runs put it inside their 1 s.
FAULT_START = {"small": 400.0, "tiny": 0.2}


def shifted_faults(base: str, start: float, length: float | None = None) -> str:
    """Override: the ``faults`` of scenario file ``base`` moved to begin at ``start`` s (and, if
    ``length`` is given, to last ``length`` s each)."""
    specs = tomllib.loads((ROOT / base).read_text())["faults"]
    first = min(float(f["start"]) for f in specs)
    moved = []
    for spec in specs:
        f = dict(spec, start=start + (float(spec["start"]) - first))
        if "stop" in spec:
            span = length if length is not None else float(spec["stop"]) - float(spec["start"])
            f["stop"] = f["start"] + span
        moved.append("{" + ", ".join(f"{k}={toml_value(v)}" for k, v in f.items()) + "}")
    return "faults=[" + ", ".join(moved) + "]"


def _fault_part(name: str, base: str) -> Part:
    over = ("world.obstacles.seed=105",) if name == "obstacle_avoidance" else ()  # as §6.5.1.2
    scaled = {
        "small": (shifted_faults(base, FAULT_START["small"]),),
        "tiny": (shifted_faults(base, FAULT_START["tiny"], 0.5),),
    }
    return Part(name, over, base=base, scaled=scaled)


def fault_window(summary: dict[str, Any], robot: int = 0) -> tuple[float, float]:
    """(start, stop) s of the first fault scheduled on ``robot`` (summary key ``faults``)."""
    for f in summary["faults"]:
        if f["robot"] == robot:
            return float(f["start"]), math.inf if f["stop"] is None else float(f["stop"])
    raise KeyError(f"no fault on robot {robot} in this run")


def _spans(summary: dict[str, Any], robot: int = 0) -> list[tuple[float, float]]:
    """``robots[robot].excluded_intervals``: [t0, t1] s with fitness below zero."""
    return [(float(a), float(b)) for a, b in summary["robots"][robot]["excluded_intervals"]]


def _exclusions(summary: dict[str, Any], robot: int = 0) -> list[tuple[float, float]]:
    """Robot ``robot``'s exclusion intervals that overlap its fault (including one that was
    already under way when the fault began)."""
    start, stop = fault_window(summary, robot)
    return [(a, b) for a, b in _spans(summary, robot) if a <= stop and b > start]


def excluded_intervals(summary: dict[str, Any], sim: Any = None) -> float:
    """How many exclusions of robot 0 overlap its fault (the thesis marks one)."""
    return float(len(_exclusions(summary)))


def allocations_while_excluded(summary: dict[str, Any], sim: Any = None) -> float:
    """Allocations to robot 0 (``robots[0].allocation_times``) inside any of its exclusions."""
    spans = _spans(summary)
    awards = [float(t) for t in summary["robots"][0]["allocation_times"]]
    return float(sum(any(a <= t < b for a, b in spans) for t in awards))


def exclusion_delay(summary: dict[str, Any], sim: Any = None) -> float:
    """When robot 0's first exclusion overlapping its fault began, s after the fault began
    (negative: it was already excluded); NaN if there was none."""
    spans = _exclusions(summary)
    return spans[0][0] - fault_window(summary)[0] if spans else NAN


def recovery(summary: dict[str, Any], sim: Any = None) -> float:
    """End of robot 0's last exclusion overlapping its fault − the fault's end (s); NaN if
    there was none, or if it was still excluded when the run ended (not recovered)."""
    spans = _exclusions(summary)
    if not spans or spans[-1][1] >= summary["sim_time_s"] - 1e-9:
        return NAN
    return spans[-1][1] - fault_window(summary)[1]


def recovered(summary: dict[str, Any], sim: Any = None) -> float:
    """1 when robot 0's last exclusion overlapping its fault ended before the run did, 0 when
    it was still excluded at the end, NaN when it was never excluded during the fault."""
    spans = _exclusions(summary)
    if not spans:
        return NAN
    return float(spans[-1][1] < summary["sim_time_s"] - 1e-9)


def _excluded_time(spans: list[tuple[float, float]], lo: float, hi: float) -> float:
    return float(sum(max(0.0, min(b, hi) - max(a, lo)) for a, b in spans))


def excluded_pct_during_fault(summary: dict[str, Any], sim: Any = None) -> float:
    """% of its fault window that robot 0 was excluded from allocation."""
    start, stop = fault_window(summary)
    stop = min(stop, summary["sim_time_s"])
    if stop <= start:
        return NAN
    return 100.0 * _excluded_time(_spans(summary), start, stop) / (stop - start)


def healthy_excluded_pct(summary: dict[str, Any], sim: Any = None) -> float:
    """% of the run that the healthy robots (all but robot 0) were excluded, on average (the
    control: §6.5.3 shows them allocated throughout)."""
    end = summary["sim_time_s"]
    n = len(summary["robots"])
    spent = [_excluded_time(_spans(summary, i), 0.0, end) for i in range(1, n)]
    return 100.0 * float(np.mean(spent)) / end if spent and end > 0 else NAN


def allocations_during_fault(summary: dict[str, Any], sim: Any = None) -> float:
    """Allocations to robot 0 between its fault's start and end."""
    start, stop = fault_window(summary)
    return float(sum(start <= float(t) < stop for t in summary["robots"][0]["allocation_times"]))


def allocations_before_fault(summary: dict[str, Any], sim: Any = None) -> float:
    """Allocations to robot 0 during the same length of time just before its fault."""
    start, stop = fault_window(summary)
    lo = start - (stop - start)
    return float(sum(lo <= float(t) < start for t in summary["robots"][0]["allocation_times"]))


FAULTS = Experiment(
    name="faults",
    description="a faulty robot (1000-2000 s) is excluded from allocation and recovers",
    section="§6.5.3 Tables 17-23",
    overrides=BEHAVIOR + TABLE11_MAPS,
    parts=tuple(_fault_part(name, base) for name, base in FAULT_PARTS.items()),
    metrics=(
        Metric(
            "excluded_intervals",
            excluded_intervals,
            "",
            "exclusions of robot 0 overlapping the fault",
        ),
        Metric(
            "faulty_allocations_while_excluded",
            allocations_while_excluded,
            "",
            "allocations to robot 0 while excluded",
        ),
        Metric(
            "exclusion_delay_s",
            exclusion_delay,
            "s",
            "when robot 0 was first excluded, after the fault's start",
        ),
        Metric("recovery_s", recovery, "s", "end of robot 0's last exclusion − fault end"),
        Metric("recovered", recovered, "", "1 if robot 0 was allocated again before the end"),
        Metric(
            "excluded_pct_during_fault",
            excluded_pct_during_fault,
            "%",
            "share of the fault window robot 0 was excluded",
        ),
        Metric(
            "healthy_excluded_pct",
            healthy_excluded_pct,
            "%",
            "share of the run the healthy robots were excluded",
        ),
        Metric(
            "allocations_during_fault",
            allocations_during_fault,
            "",
            "allocations to robot 0 while faulty",
        ),
        Metric(
            "allocations_before_fault",
            allocations_before_fault,
            "",
            "allocations to robot 0 in as long a time before the fault",
        ),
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
                f"{p}.exclusion_delay_s",
                "exclusion_delay_s",
                where={"part": p},
                thesis=start,
                unit="s",
                note="first exclusion, relative to the fault's start",
            ),
            ReportKey(
                f"{p}.recovery_s",
                "recovery_s",
                where={"part": p},
                thesis=rec,
                unit="s",
                note="fitness back to ≥ 0, relative to the fault's end (NaN: not recovered)",
            ),
            ReportKey(
                f"{p}.recovered_fraction",
                "recovered",
                where={"part": p},
                thesis=1.0,
                note="fraction of excluded runs whose fitness came back to ≥ 0",
            ),
            ReportKey(
                f"{p}.excluded_pct_during_fault",
                "excluded_pct_during_fault",
                where={"part": p},
                unit="%",
                thesis=100.0 * (1000.0 - start) / 1000.0,
                note="from the exclusion start to the fault's end (Figs 92, 94, 96)",
            ),
            ReportKey(
                f"{p}.healthy_excluded_pct",
                "healthy_excluded_pct",
                where={"part": p},
                unit="%",
                thesis=0.0,
                note="healthy robots stay allocatable",
            ),
            ReportKey(
                f"{p}.allocations_during_fault",
                "allocations_during_fault",
                where={"part": p},
                note="Figs 92, 94, 96: far fewer than before the fault",
            ),
            ReportKey(
                f"{p}.allocations_before_fault",
                "allocations_before_fault",
                where={"part": p},
            ),
        )
    ),
    scales={
        "tiny": Scale(1, ("run.duration=1.0",)),
        "small": Scale(1, ("run.duration=2400.0",)),
        "full": Scale(10, ("run.duration=3600.0",)),
    },
)
