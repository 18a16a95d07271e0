"""Task allocation metrics of thesis §6.5.1: fairness, convergence to the fair share, linearity.

All are pure functions of per-robot task counts or of a completion log
(``(t, robot, ...)`` rows, as ``TaskManager.completion_log`` records them).
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence

import numpy as np

__all__ = ["fairness", "shares", "cumulative_counts", "convergence_time", "linearity"]


def shares(counts: Sequence[float] | np.ndarray) -> np.ndarray:
    """Normalised allocations f_i = counts_i / Σ counts (all zero when nothing was allocated)."""
    c = np.asarray(counts, dtype=float)
    total = c.sum()
    return c / total if total > 0 else np.zeros_like(c)


def fairness(counts: Sequence[float] | np.ndarray) -> float:
    """Total fairness ρ = Σ_i max(f_i − μ, 0) of §6.5.1 ([48]); 0 is perfectly fair.

    f_i are the normalised allocations and μ their mean (1/N). Table 13's shares
    (27, 21.5, 19.5, 18.5, 13.5 %) give 0.085 (the thesis: 0.0847).
    """
    f = shares(counts)
    if len(f) == 0:
        return 0.0
    return float(np.sum(np.maximum(f - f.mean(), 0.0)))


def cumulative_counts(
    log: Iterable[Sequence[float]], n_robots: int, times: np.ndarray
) -> np.ndarray:
    """(len(times), n_robots) tasks completed by each robot up to each time in ``times`` (s)."""
    rows = [(float(r[0]), int(r[1])) for r in log]
    times = np.asarray(times, dtype=float)
    out = np.zeros((len(times), n_robots), dtype=np.int64)
    if not rows:
        return out
    t_done = np.array([r[0] for r in rows])
    robot = np.array([r[1] for r in rows])
    for i in range(n_robots):
        out[:, i] = np.searchsorted(np.sort(t_done[robot == i]), times, side="right")
    return out


def convergence_time(
    times: np.ndarray,
    cumulative: np.ndarray,
    tolerance: float = 0.05,
    target: Sequence[float] | None = None,
) -> float | None:
    """Earliest time (s) from which every robot's share stays within ``tolerance`` of
    ``target`` (default the fair share 1/N, "convergence to 20 percent", §6.5.1.1);
    None if it never settles."""
    times = np.asarray(times, dtype=float)
    cum = np.asarray(cumulative, dtype=float)
    n = cum.shape[1]
    goal = np.full(n, 1.0 / n) if target is None else np.asarray(target, dtype=float)
    total = cum.sum(axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        frac = cum / total[:, None]
    ok = (total > 0) & np.all(np.abs(frac - goal) <= tolerance, axis=1)
    if not ok.any() or not ok[-1]:
        return None
    bad = np.nonzero(~ok)[0]
    first = 0 if len(bad) == 0 else bad[-1] + 1
    return float(times[first])


def linearity(times: np.ndarray, cumulative_total: np.ndarray) -> float:
    """R² of a least-squares line through the cumulative allocations against time (§6.5.1.1:
    "task allocation rate ... should be linear"); 1 is perfectly linear."""
    t = np.asarray(times, dtype=float)
    y = np.asarray(cumulative_total, dtype=float)
    if len(t) < 3:
        return float("nan")
    if np.ptp(y) == 0:
        return 1.0
    slope, intercept = np.polyfit(t, y, 1)
    residual = y - (slope * t + intercept)
    return float(1.0 - residual.var() / y.var())
