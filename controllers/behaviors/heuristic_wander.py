"""Heuristic wander behavior (thesis §3.2.2.4, §3.2.3.4).

At its start, and again every ``dwell`` s, the behavior rotates the robot's current direction
about the terrain normal n̂ by a random angle: θ uniform in [−θmax, θmax], quantised to a
multiple kθres of the turning resolution (|k| ≤ ⌊θmax/θres⌋, the printed step 4). It then pulls
with the constant Table 1 magnitude (F1 = 40) along that held direction, re-projected each tick
onto the tangent plane of the terrain under the robot.

Speed: the pull only changes when the held direction or the terrain normal does, so it is kept
(read-only) and recomputed when either changes: on flat ground that is once per dwell.
"""

from __future__ import annotations

import math

import numpy as np

from controllers.behaviors.base import ZERO3, Behavior, BehaviorOutput, Stimulus
from controllers.fields import FieldParams, vector_length


def rotate_about(v: np.ndarray, axis: np.ndarray, angle: float) -> np.ndarray:
    """Rodrigues rotation of ``v`` (3,) about unit ``axis`` (3,) by ``angle`` rad (CCW):
    v·c + (axis × v)·s + axis·(axis·v)·(1 − c), per component in floats: the same operations
    as numpy's elementwise form and ``np.cross``, without their per-call overhead."""
    c, s = math.cos(angle), math.sin(angle)
    k = float(np.dot(axis, v))
    ax, ay, az = axis.tolist()
    vx, vy, vz = v.tolist()
    cx, cy, cz = ay * vz - az * vy, az * vx - ax * vz, ax * vy - ay * vx  # axis × v
    one_c = 1.0 - c
    return np.array(
        [
            vx * c + cx * s + ax * k * one_c,
            vy * c + cy * s + ay * k * one_c,
            vz * c + cz * s + az * k * one_c,
        ]
    )


def quantised_angle(rng: np.random.Generator, theta_max: float, theta_res: float) -> float:
    """θ ~ U(−θmax, θmax) rounded to a multiple of θres within ±⌊θmax/θres⌋·θres (rad)."""
    k_max = math.floor(theta_max / theta_res + 1e-9)
    k = round(rng.uniform(-theta_max, theta_max) / theta_res)
    return max(-k_max, min(k_max, k)) * theta_res


def tangent_unit(v: np.ndarray, normal: np.ndarray) -> np.ndarray | None:
    """``v`` projected onto the plane with ``normal`` and normalised; None if it vanishes."""
    t = v - float(np.dot(v, normal)) * normal
    n = vector_length(t)
    return t / n if n > 1e-9 else None


class HeuristicWander(Behavior):
    """Constant-magnitude pull along a randomly rotated direction held for ``dwell`` s.

    ``theta_max`` and ``theta_res`` are in radians.
    """

    name = "heuristic_wander"

    def __init__(
        self,
        params: FieldParams,
        rng: np.random.Generator,
        theta_max: float,
        theta_res: float,
        dwell: float,
    ) -> None:
        self.params = params
        self.rng = rng
        self.theta_max = theta_max
        self.theta_res = theta_res
        self.dwell = dwell
        self.reset()

    def reset(self) -> None:
        self.direction: np.ndarray | None = None
        self.since = -math.inf
        self._pull_normal: bytes | None = None  # terrain normal (bytes) the pull is kept for
        self._pull = ZERO3
        self._pulls = False

    def _update_pull(self, normal: np.ndarray) -> None:
        """The constant-magnitude pull (3,) along the held direction re-projected onto the plane
        with terrain ``normal`` (3,), kept read-only with whether it is non-zero."""
        w = tangent_unit(self.direction, normal)
        if w is None:
            w = self.direction
        mag = self.params.at(0.0)
        pull = mag * w
        pull.flags.writeable = False
        self._pull, self._pulls = pull, mag > 0.0
        self._pull_normal = normal.tobytes()

    def respond(self, stimulus: Stimulus) -> BehaviorOutput:
        p = stimulus.perception
        n = p.terrain_normal
        if self.direction is None or p.time - self.since >= self.dwell:
            d = tangent_unit(p.heading, n)
            if d is None:
                d = tangent_unit(np.array([1.0, 0.0, 0.0]), n)
            angle = quantised_angle(self.rng, self.theta_max, self.theta_res)
            self.direction = rotate_about(d, n, angle)
            self.since = p.time
            self._pull_normal = None
        if n.tobytes() != self._pull_normal:
            self._update_pull(n)
        return BehaviorOutput(self._pull, self._pulls, {"age": p.time - self.since})
