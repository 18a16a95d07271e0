"""The evaluators of the hybrid coordination (§3.2.1.1, Figs 10-11) as functions of k robots'
arrays: Evaluator 1's goal exception and its path test, Evaluator 2's choice between target
reaching and communication, Evaluator 3's gate of heuristic wander.
:class:`controllers.coordination.SwarmCoordination` applies them; distances in m."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

#: ``activity["evaluator2"]`` for Evaluator 2's winner (also the winner's code in arrays).
NONE, TARGET_WINS, COMMUNICATION_WINS = 0, 1, 2


def paths_clear(
    positions: np.ndarray,
    goals: np.ndarray,
    counts: np.ndarray,
    points: np.ndarray,
    half_width: float,
) -> np.ndarray:
    """(m,) bool: for each of m robots at ``positions`` (m, 3) m with a goal at ``goals``
    (m, 3) m, that none of its obstacle particles lies between them within ``half_width`` m
    of the straight path, in plan view. ``points`` (P, 3) m are the robots' particles robot
    after robot, ``counts`` (m,) of them each. A goal at the robot's own position is clear."""
    owner = np.arange(len(counts)).repeat(counts)
    d = goals[:, :2] - positions[:, :2]
    length = np.sqrt(d[:, 0] * d[:, 0] + d[:, 1] * d[:, 1])  # = np.linalg.norm, row by row
    real = length >= 1e-9
    u = d / np.where(real, length, 1.0)[:, None]
    rel = points[:, :2] - positions[owner, :2]
    along = rel[:, 0] * u[owner, 0] + rel[:, 1] * u[owner, 1]
    across = np.abs(rel[:, 1] * u[owner, 0] - rel[:, 0] * u[owner, 1])
    blocks = (along > 0.0) & (along < length[owner]) & (across < half_width) & real[owner]
    return np.bincount(owner[blocks], minlength=len(counts)) == 0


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
    paths_clear_at: Callable[[np.ndarray], np.ndarray],
) -> np.ndarray:
    """Evaluator 1's goal exception of k robots: True where a ``candidates`` robot's goal
    ``goal_distance`` (k,) m away is nearer than its nearest slope point / banned region
    (``near_monitor``) and either nearer than its nearest obstacle particle (``near_obstacle``)
    or its path is clear: ``paths_clear_at(js)`` (bool, one per robot of ``js``), called once
    with the robots ``js`` the distances do not decide, if any."""
    within = candidates & (goal_distance < near_monitor)
    nearer = goal_distance < near_obstacle
    spared = within & nearer
    undecided = (within & ~nearer).nonzero()[0]
    if len(undecided):
        spared[undecided] = paths_clear_at(undecided)
    return spared


def evaluator3(adaptive_active: np.ndarray, goal_active: np.ndarray) -> np.ndarray:
    """Evaluator 3 of k robots (k,) bool: heuristic wander may act where adaptive wander is not
    active (no wander point, or inhibited) and no level-2 goal is being pursued (§3.2.1.1)."""
    return ~adaptive_active & ~goal_active
