"""The evaluators of the hybrid coordination (§3.2.1.1, Figs 10-11) as functions of k robots'
arrays: Evaluator 1's goal exception and its path test, Evaluator 2's choice between target
reaching and communication, Evaluator 3's gate of heuristic wander.
:class:`controllers.coordination.SwarmCoordination` applies them; distances in m."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from controllers.fields import vector_length

#: ``activity["evaluator2"]`` for Evaluator 2's winner (also the winner's code in arrays).
NONE, TARGET_WINS, COMMUNICATION_WINS = 0, 1, 2


def path_clear(
    position: np.ndarray, goal: np.ndarray, points: np.ndarray, half_width: float
) -> bool:
    """True when no obstacle particle of ``points`` (k, 3) lies between ``position`` and
    ``goal`` (both (3,), m) within ``half_width`` m of the straight path, in plan view."""
    pts = np.asarray(points, dtype=float)
    if pts.ndim != 2:
        pts = pts.reshape(-1, 3)
    d = np.asarray(goal, dtype=float)[:2] - position[:2]
    length = vector_length(d)
    if len(pts) == 0 or length < 1e-9:
        return True
    u = d / length
    rel = pts[:, :2] - position[:2]
    along = rel @ u
    across = np.abs(rel @ np.array([-u[1], u[0]]))
    return not bool(((along > 0.0) & (along < length) & (across < half_width)).any())


def evaluator2(
    target: np.ndarray,
    communication: np.ndarray,
    target_distance: np.ndarray,
    communication_distance: np.ndarray,
    previous: np.ndarray,
) -> np.ndarray:
    """Evaluator 2 (Fig 11) of k robots: the winner's code (k,) (:data:`NONE`,
    :data:`TARGET_WINS`, :data:`COMMUNICATION_WINS`) from whether ``target`` reaching and
    ``communication`` act (k,) bool, their goals' distances (k,) m and each robot's
    ``previous`` winner. Communication keeps priority if it won at the previous step;
    otherwise, when both act, the nearer goal wins (ties: target reaching)."""
    keeps = communication & ((previous == COMMUNICATION_WINS) | ~target)
    nearer = np.where(communication_distance < target_distance, COMMUNICATION_WINS, TARGET_WINS)
    both = np.where(communication, nearer, TARGET_WINS)
    return np.where(keeps, COMMUNICATION_WINS, np.where(target, both, NONE)).astype(np.int8)


def goal_spared(
    goal_distance: np.ndarray,
    near_obstacle: np.ndarray,
    near_monitor: np.ndarray,
    candidates: np.ndarray,
    path_clear_at: Callable[[int], bool],
) -> np.ndarray:
    """Evaluator 1's goal exception of k robots: True where a ``candidates`` robot's goal
    ``goal_distance`` (k,) m away is nearer than its nearest slope point / banned region
    (``near_monitor``) and either nearer than its nearest obstacle particle (``near_obstacle``)
    or ``path_clear_at(j)`` (called only for the robots ``j`` the distances do not decide)."""
    within = candidates & (goal_distance < near_monitor)
    nearer = goal_distance < near_obstacle
    spared = within & nearer
    for j in (within & ~nearer).nonzero()[0].tolist():
        spared[j] = path_clear_at(j)
    return spared


def evaluator3(adaptive_active: np.ndarray, goal_active: np.ndarray) -> np.ndarray:
    """Evaluator 3 of k robots (k,) bool: heuristic wander may act where adaptive wander is not
    active (no wander point, or inhibited) and no level-2 goal is being pursued (§3.2.1.1)."""
    return ~adaptive_active & ~goal_active
